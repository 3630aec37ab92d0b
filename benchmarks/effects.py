"""The fast engine with every actuator effect on, against numpy + solve_ivp.

    python benchmarks/effects.py            # three rows, 3 repeats (~2-3 min)
    python benchmarks/effects.py --repeats 1

Law (a) (eq. 2-3, the paper's gains) on the Table I arm tracking eq. 22
with a constant disturbance, 10 s, with a torque limit (8, 3) N m, a rate
limit of 200 N m/s, a 10 ms torque lag, viscous + Coulomb + Stribeck
friction and back-calculation anti-windup of the integral; the second row
runs the law as a digital controller (5 ms, one-sample delay) as well, and
the third adds the sensors: a 4096-count encoder, noise of std 1e-4 rad
(seed 1) and the velocity estimated (backward difference, 20 ms filter).

The baseline is written here, independently of the package (no manipctl
import in it): numpy arithmetic on the arm of Table I, the law, the effects
as a student would write them from the guide page (docs/guide/effects.md),
passed to ``scipy.integrate.solve_ivp`` (RK45) -- one call for the
continuous row, one per sample for the sampled row.  Each time is the
minimum over the repeats, after a warm-up run of the fast engine (numba's
compile or its disk cache).  Printed: the times, the ratio fast / baseline
(target <= 0.02) and the largest state difference between the two (a check
that both simulate the same loop).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.integrate import solve_ivp

# --- the baseline: no manipctl below this line until run_fast ----------------
# the arm of Table I is the other benchmarks' baseline (benchmarks/baseline.py)
from baseline import arm_terms  # noqa: E402

KD, KP, KI = 12.0, 21.0, 10.0
D_EXT = np.array([1.0, 0.5])
LIMIT = np.array([8.0, 3.0])
RATE = 200.0
LAG = 0.01
B, FC, FS, W, VS = 0.3, 0.8, 0.4, 0.05, 0.2
KAW = 1.0
T_FINAL = 10.0
SAMPLE = 0.005
COUNTS, NOISE, SEED, TAU_V = 4096, 1e-4, 1, 0.02


def _reference(t):
    # eq. 22: 0.5 sin(t), 0.5 cos(t)
    ph = np.array([0.0, np.pi / 2])
    return (0.5 * np.sin(t + ph), 0.5 * np.cos(t + ph),
            -0.5 * np.sin(t + ph))


def _law(t, q, dq, z):
    """Law (a)'s torque and its integral's rate, anti-windup included."""
    qd, dqd, ddqd = _reference(t)
    D, C, G = arm_terms(q, dq)
    tau = D @ (ddqd + KD * (dqd - dq) + KP * (qd - q) + KI * z) + C @ dq + G
    c = np.clip(tau, -LIMIT, LIMIT)
    return c, (qd - q) + KAW * (c - tau)   # ki > 0: z raises tau


def _plant(dq, q, w, c):
    """The arm under the limited command c: accelerations and w'."""
    u = np.clip(w, -LIMIT, LIMIT)
    f = -(B * dq + (FC + FS * np.exp(-(dq / VS) ** 2)) * np.tanh(dq / W))
    D, C, G = arm_terms(q, dq)
    ddq = np.linalg.solve(D, u + D_EXT + f - C @ dq - G)
    return ddq, np.clip((c - w) / LAG, -RATE, RATE)


def baseline_continuous(rtol, atol):
    def rhs(t, x):
        q, dq, z, w = x[0:2], x[2:4], x[4:6], x[6:8]
        c, dz = _law(t, q, dq, z)
        ddq, dw = _plant(dq, q, w, c)
        return np.concatenate([dq, ddq, dz, dw])

    t_eval = np.linspace(0.0, T_FINAL, 1001)
    sol = solve_ivp(rhs, (0.0, T_FINAL), np.zeros(8), t_eval=t_eval,
                    rtol=rtol, atol=atol)
    return sol.t, sol.y


def baseline_sampled(rtol, atol, sensors=False):
    """Zero-order hold: z stepped by forward Euler, one-sample delay.

    With `sensors` the law reads the quantised, noisy encoder (one normal
    draw per joint and sample from ``default_rng(SEED)``) and the filtered
    backward difference of the readings, as the guide page describes.
    """
    x = np.zeros(8)
    register = np.zeros(2)
    ts, xs = [0.0], [x.copy()]
    n = int(round(T_FINAL / SAMPLE))
    rng = np.random.default_rng(SEED)
    delta = 2 * np.pi / COUNTS
    a = np.exp(-SAMPLE / TAU_V)
    previous, estimate = None, np.zeros(2)
    for k in range(n):
        tk = k * SAMPLE
        q, dq, z = x[0:2], x[2:4], x[4:6]
        if sensors:
            q = delta * np.round(q / delta) + NOISE * rng.standard_normal(2)
            v = (q - (q if previous is None else previous)) / SAMPLE
            estimate = a * estimate + (1 - a) * v
            previous, dq = q, estimate
        qd, dqd, ddqd = _reference(tk)
        D, C, G = arm_terms(q, dq)
        tau = D @ (ddqd + KD * (dqd - dq) + KP * (qd - q) + KI * z) \
            + C @ dq + G
        excess = np.clip(tau, -LIMIT, LIMIT) - tau
        z_next = z + SAMPLE * ((qd - q) + KAW * excess)
        held, register = register, tau
        c = np.clip(held, -LIMIT, LIMIT)

        def rhs(t, y, c=c):
            ddq, dw = _plant(y[2:4], y[0:2], y[4:6], c)
            return np.concatenate([y[2:4], ddq, dw])

        sol = solve_ivp(rhs, (tk, tk + SAMPLE),
                        np.concatenate([x[0:4], x[6:8]]), rtol=rtol,
                        atol=atol)
        y = sol.y[:, -1]
        x = np.concatenate([y[0:4], z_next, y[4:6]])
        ts.append((k + 1) * SAMPLE)
        xs.append(x.copy())
    return np.array(ts), np.array(xs).T


# --- the package --------------------------------------------------------------

def run_fast(sampled, rtol, atol, sensors=False):
    import manipctl as mc
    kw = dict(disturbance=tuple(D_EXT), t_final=T_FINAL, rtol=rtol, atol=atol,
              actuator=mc.Actuator(torque_limit=tuple(LIMIT), rate_limit=RATE,
                                   torque_lag=LAG),
              friction=mc.Friction(viscous=B, coulomb=FC, stribeck=FS,
                                   width=W, stribeck_velocity=VS),
              anti_windup=mc.AntiWindup("back-calculation", kaw=KAW))
    if sampled:
        kw.update(sample_time=SAMPLE, delay=True,
                  t_eval=np.linspace(0.0, T_FINAL, 1001))
    if sensors:
        kw.update(sensors=mc.Sensors(quantization=COUNTS, noise=NOISE,
                                     seed=SEED, velocity="estimated",
                                     velocity_filter=TAU_V))
    else:
        kw.update(t_eval=np.linspace(0.0, T_FINAL, 1001))
    return mc.simulate("inverse-dynamics", engine="fast", **kw)


def _best(fn, repeats):
    best, out = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best, out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--rtol", type=float, default=1e-8)
    p.add_argument("--atol", type=float, default=1e-10)
    args = p.parse_args(argv)
    rows = []
    for name, sampled, sense, base in (
            ("continuous", False, False, baseline_continuous),
            ("sampled 5 ms + delay", True, False, baseline_sampled),
            ("sampled + sensors", True, True, baseline_sampled)):
        kw = dict(sensors=True) if sense else {}
        run_fast(sampled, args.rtol, args.atol, **kw)   # warm-up: compile
        tb, (t, x) = _best(lambda: base(args.rtol, args.atol, **kw),
                           args.repeats)
        tf, res = _best(lambda: run_fast(sampled, args.rtol, args.atol, **kw),
                        args.repeats)
        xf = np.vstack([res.q, res.dq, res.controller_states])
        # the baseline's states at the fast run's output times (the
        # sampled baseline records the sample instants: every other one)
        pick = np.searchsorted(t, res.t - 1e-12)
        dx = float(np.max(np.abs(xf - x[:6, pick])))
        rows.append((name, res.engine, tb, tf, tf / tb, dx))
    print(f"{'row':22s} {'engine':13s} {'baseline s':>10s} {'fast s':>8s} "
          f"{'ratio':>7s} {'max |dx|':>9s}")
    for name, engine, tb, tf, ratio, dx in rows:
        print(f"{name:22s} {engine:13s} {tb:10.3f} {tf:8.4f} {ratio:7.4f} "
              f"{dx:9.2e}")
    worst = max(r[4] for r in rows)
    print(f"ratio: {worst:.4f} (target <= 0.02: "
          f"{'met' if worst <= 0.02 else 'NOT met'})")


if __name__ == "__main__":
    main()
