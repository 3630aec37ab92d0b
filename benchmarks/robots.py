"""Benchmark: law (a) on serial arms, fast engine against pinocchio (issue 24).

Run from the repository root (needs the ``robots`` extra: pinocchio and
example-robot-data; numba for the compiled columns)::

    python benchmarks/robots.py              # both parts, a few minutes
    python benchmarks/robots.py --json       # the same numbers as JSON

**The headline**: a 10 s run of law (a) (eq. 2-3, the default gains) on the
Panda at rtol 1e-8 / atol 1e-10, ``mc.simulate(engine='fast')`` (warm: the
compile, once per installation, is not timed), against a baseline that
shares no code with the package: law (a) written out on ``pin.rnea`` (the
computed torque) and ``pin.aba`` (the arm's acceleration) as the
right-hand side of ``scipy.integrate.solve_ivp`` (RK45, same tolerances,
same output grid).  Both solve the same problem (their final states are
checked to agree to the tolerance's order); the ratio of wall times is the
figure of merit (target: 0.1 or less), each the best of 5 rounds of one
fast run then one baseline run (interleaved, so that a change of the
machine's load hits both).  The same pair is then timed on
random revolute DH chains of n = 2 ... 7 joints, per right-hand-side
evaluation (wall time over ``nfev``; both take the same steps).

**The table** -- for the planar 2 and 3 links (as standard-DH serial
chains, so the serial kernels run), ``puma560`` (6), ``panda`` (7) and a
random 7-joint DH chain -- times one evaluation, in microseconds (minimum
over repeats):

free arm, ``q'' = D^-1 (u - C q' - G)``
  ``kernel``  manipctl's ``acceleration_k`` (CRBA + Newton--Euler +
  Cholesky), numba-compiled, called from Python with preallocated output;
  ``method``  ``SerialArm.acceleration`` (what the block engine calls);
  ``pin.aba`` pinocchio's articulated-body algorithm (C++), the yardstick.

closed loop of law (a), the whole right-hand side ``x' = f(t, x)``
(reference, eq. 2-3 torque by one Newton--Euler pass, the arm's
acceleration, the integrator state)
  ``py``      a Python right-hand side calling manipctl's compiled kernels;
  ``jit``     the same right-hand side compiled as one numba function (what
  a compiled engine runs: no Python in the loop);
  ``block``   the block engine's right-hand side (python-control's
  interconnection of reference, law and arm: what ``simulate(engine=
  'block')`` pays per evaluation);
  ``pin``     a Python right-hand side calling ``pin.rnea`` and ``pin.aba``
  (the baseline of issue 24, sharing no code with the package).

Ratios are to pinocchio (``kernel / aba``, ``jit / pin`` ...).  The
pinocchio model of each arm is built from the arm's own arrays (joint
placements, axes, inertias, armature) with pinocchio's API; the script
first checks that ``pin.aba`` and ``acceleration_k`` agree to 1e-9 on it.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import timeit

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)

import manipctl as mc  # noqa: E402
from manipctl.model import serial  # noqa: E402

GAINS = {"kd": 12.0, "kp": 21.0, "ki": 10.0}


# ---------------------------------------------------------------------------
# The arms
# ---------------------------------------------------------------------------

def planar_dh(n):
    """The Table I link on every joint, as a standard-DH chain (gravity -y)."""
    return mc.serial_arm([[0, 0, 1.0, 0]] * n, masses=[1.0] * n,
                         com=[[-0.5, 0, 0]] * n,
                         inertias=[[0, 1 / 12, 1 / 12]] * n,
                         gravity=[0, -9.81, 0], name=f"planar {n}")


def random_dh(n=7, seed=24):
    """A random revolute DH chain with full inertia tensors and motors."""
    r = np.random.default_rng(seed)
    rows = np.column_stack([r.uniform(-1, 1, n), r.uniform(0, 0.3, n),
                            r.uniform(0.05, 0.4, n),
                            r.choice([-math.pi / 2, 0, math.pi / 2], n)])
    inertias = []
    for _ in range(n):
        A = r.normal(size=(3, 3))
        inertias.append(A @ A.T * 0.02 + 0.005 * np.eye(3))
    return mc.serial_arm(rows, masses=r.uniform(0.5, 3.0, n),
                         com=r.normal(size=(n, 3)) * 0.05, inertias=inertias,
                         motor_inertia=[1e-4] * n, gear_ratio=[50] * n,
                         name=f"random DH {n}")


def arms():
    """``(label, arm)`` for the table's rows."""
    out = [("planar 2", planar_dh(2)), ("planar 3", planar_dh(3)),
           ("puma560", mc.arm("puma560"))]
    try:
        out.append(("panda", mc.arm("panda")))
    except ValueError as exc:        # no example-robot-data
        print(f"(panda skipped: {exc})", file=sys.stderr)
    out.append(("random DH 7", random_dh(7)))
    return out


def pin_model(pin, arm):
    """A pinocchio model of `arm` from its arrays (one body per joint)."""
    a = arm.arrays
    model = pin.Model()
    model.gravity = pin.Motion(np.asarray(a["gravity"], float), np.zeros(3))
    parent = 0
    for i in range(arm.n):
        axis = np.asarray(a["axes"][i], float)
        if a["joint_types"][i] == serial.REVOLUTE:
            joint = pin.JointModelRevoluteUnaligned(axis)
        else:
            joint = pin.JointModelPrismaticUnaligned(axis)
        placement = pin.SE3(np.asarray(a["rotations"][i], float),
                            np.asarray(a["positions"][i], float))
        parent = model.addJoint(parent, joint, placement, f"j{i + 1}")
        inertia = np.asarray(a["inertias"][i], float)
        mass = float(a["masses"][i])
        model.appendBodyToJoint(
            parent, pin.Inertia(mass, np.asarray(a["com"][i], float),
                                inertia), pin.SE3.Identity())
    model.armature = np.asarray(a["armature"], float)
    return model


# ---------------------------------------------------------------------------
# Right-hand sides
# ---------------------------------------------------------------------------

def _phases(n):
    # eq. 22 for n joints, q_d,i = 0.5 sin(t + (i - 1) pi / 2), written out
    return np.arange(n) * math.pi / 2


def mc_rhs(arm):
    """Law (a)'s closed loop, in Python, on manipctl's compiled kernels."""
    k = serial.KERNELS.get()
    c = arm.constants()
    n = arm.n
    phase = _phases(n)
    kd, kp, ki = GAINS["kd"], GAINS["kp"], GAINS["ki"]
    u, acc = np.empty(n), np.empty(n)

    def rhs(t, x):
        q, dq, z = x[:n], x[n:2 * n], x[2 * n:]
        s, co = np.sin(t + phase), np.cos(t + phase)
        e, de = q - 0.5 * s, dq - 0.5 * co
        v = -0.5 * s - kd * de - kp * e - ki * z
        k.rnea_k(c, q, dq, dq, v, 1.0, u)
        k.acceleration_k(c, q, dq, u, acc)
        return np.concatenate([dq, acc, e])
    return rhs


def jit_rhs(arm):
    """The same right-hand side compiled as one numba function."""
    import numba
    serial.register_jitable()
    rnea_k, acceleration_k = serial.rnea_k, serial.acceleration_k
    kd, kp, ki = GAINS["kd"], GAINS["kp"], GAINS["ki"]

    @numba.njit(cache=False)
    def rhs(t, x, c, phase, out):
        n = phase.size
        q, dq, z = x[:n], x[n:2 * n], x[2 * n:]
        v = np.empty(n)
        e = np.empty(n)
        for i in range(n):
            s, co = math.sin(t + phase[i]), math.cos(t + phase[i])
            e[i] = q[i] - 0.5 * s
            v[i] = -0.5 * s - kd * (dq[i] - 0.5 * co) - kp * e[i] - ki * z[i]
        u = np.empty(n)
        rnea_k(c, q, dq, dq, v, 1.0, u)
        acc = np.empty(n)
        acceleration_k(c, q, dq, u, acc)
        for i in range(n):
            out[i] = dq[i]
            out[n + i] = acc[i]
            out[2 * n + i] = e[i]
    c = arm.constants()
    phase = _phases(arm.n)
    out = np.empty(3 * arm.n)

    def call(t, x):
        rhs(t, x, c, phase, out)
        return out
    return call


def pin_rhs(pin, model):
    """Law (a)'s closed loop, in Python, on pin.rnea and pin.aba."""
    data = model.createData()
    n = model.nv
    phase = _phases(n)
    kd, kp, ki = GAINS["kd"], GAINS["kp"], GAINS["ki"]

    def rhs(t, x):
        q, dq, z = x[:n], x[n:2 * n], x[2 * n:]
        s, co = np.sin(t + phase), np.cos(t + phase)
        e, de = q - 0.5 * s, dq - 0.5 * co
        v = -0.5 * s - kd * de - kp * e - ki * z
        u = pin.rnea(model, data, q, dq, v)
        acc = pin.aba(model, data, q, dq, u)
        return np.concatenate([dq, acc, e])
    return rhs


def block_rhs(arm):
    """The block engine's right-hand side for law (a) on `arm`."""
    from manipctl._compat import bound_functions
    from manipctl.sim.block import closed_loop
    scenario = mc.make_scenario("inverse-dynamics", GAINS, arm=arm, model=arm)
    ctrl = scenario.law.system(scenario.gains, model=scenario.model,
                               sample_time=scenario.sample_time)
    sys_ = closed_loop(ctrl, arm=scenario.arm, reference=scenario.reference,
                       disturbance=scenario.disturbance_mode)
    rhs, _ = bound_functions(sys_)
    d = scenario.disturbance
    return lambda t, x: rhs(t, x, d)


# ---------------------------------------------------------------------------
# The headline: whole runs, fast engine against pinocchio in solve_ivp
# ---------------------------------------------------------------------------

RUN = dict(t_final=10.0, rtol=1e-8, atol=1e-10)


def _sinusoid(arm):
    """Eq. 22 on every joint, shifted to the middle of finite joint ranges
    (the Panda's joints 4 and 6 exclude zero): 0.5 sin(t + (i - 1) pi / 2)."""
    lo, hi = arm.position_limits
    mid = np.zeros(arm.n)
    finite = np.isfinite(lo) & np.isfinite(hi)
    mid[finite] = 0.5 * (lo[finite] + hi[finite])
    return np.full(arm.n, 0.5), np.ones(arm.n), _phases(arm.n), mid


def pin_law_a(pin, model, amp, omega, phase, offset):
    """Law (a), eq. 2-3, on pin.rnea and pin.aba: ``f(t, x)`` for solve_ivp.

    ``v = q_d'' + kd (q_d' - q') + kp (q_d - q) + ki z``, ``u = rnea(q, q',
    v)``, ``q'' = aba(q, q', u)``, ``z' = q_d - q``: written here from the
    paper, not taken from the package.
    """
    data = model.createData()
    n = model.nv
    kd, kp, ki = GAINS["kd"], GAINS["kp"], GAINS["ki"]

    def rhs(t, x):
        q, dq, z = x[:n], x[n:2 * n], x[2 * n:]
        s, c = np.sin(omega * t + phase), np.cos(omega * t + phase)
        qd, dqd = offset + amp * s, amp * omega * c
        ddqd = -amp * omega ** 2 * s
        v = ddqd + kd * (dqd - dq) + kp * (qd - q) + ki * z
        u = pin.rnea(model, data, q, dq, v)
        return np.concatenate([dq, pin.aba(model, data, q, dq, u), qd - q])
    return rhs


def _best_of_interleaved(fns, repeat):
    """The best wall time of each of `fns` over `repeat` rounds, and their
    last results; each round calls every function once, in turn, so a change
    of the machine's load hits all of them alike (the ratio is what counts)."""
    best, out = [math.inf] * len(fns), [None] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            start = timeit.default_timer()
            out[i] = fn()
            best[i] = min(best[i], timeit.default_timer() - start)
    return best, out


def whole_run(arm, repeat=5):
    """Law (a) for 10 s on `arm`: the fast engine and the pinocchio baseline.

    Returns
    -------
    dict
        Wall times (s, best of `repeat` interleaved rounds), evaluations,
        cost per evaluation (us), the ratio fast / baseline and the largest
        difference of the two final states.
    """
    import pinocchio as pin
    from scipy.integrate import solve_ivp
    amp, omega, phase, offset = _sinusoid(arm)
    ref = mc.Sinusoid(amplitude=amp, omega=omega, phase=phase, offset=offset)
    n = arm.n
    x0 = np.concatenate([offset + amp * np.sin(phase), amp * omega
                         * np.cos(phase), np.zeros(n)])
    t_eval = np.linspace(0.0, RUN["t_final"], 1001)

    def fast_run():
        return mc.simulate("inverse-dynamics", GAINS, arm=arm, model=arm,
                           reference=ref, initial_state=x0[:2 * n],
                           t_eval=t_eval, engine="fast", **RUN)
    first = fast_run()          # compiles once, or loads the disk cache
    assert first.engine == "fast", first.engine
    rhs = pin_law_a(pin, pin_model(pin, arm), amp, omega, phase, offset)

    def base_run():
        return solve_ivp(rhs, (0.0, RUN["t_final"]), x0, method="RK45",
                         t_eval=t_eval, rtol=RUN["rtol"], atol=RUN["atol"])
    base_run()                  # warm as well
    (t_fast, t_base), (res, sol) = _best_of_interleaved([fast_run, base_run],
                                                        repeat)
    assert sol.success, sol.message
    x_fast = np.concatenate([res.q[:, -1], res.dq[:, -1],
                             res.controller_states[:, -1]])
    diff = float(np.abs(x_fast - sol.y[:, -1]).max())
    # the same problem: 10 s at rtol 1e-8 leave both within ~1e-7 of the
    # exact solution (the two usually take the very same steps: ~1e-15)
    assert diff < 1e-6, f"{arm.name}: the final states differ by {diff:.2g}"
    return {"arm": arm.name, "n": n, "fast_s": t_fast, "baseline_s": t_base,
            "ratio": t_fast / t_base, "nfev_fast": int(res.nfev),
            "nfev_baseline": int(sol.nfev),
            "fast_us": 1e6 * t_fast / res.nfev,
            "baseline_us": 1e6 * t_base / sol.nfev,
            "final_state_diff": diff}


def headline(repeat=5, joints=range(2, 8)):
    """The Panda run and the same pair on random DH chains of `joints`."""
    runs = [whole_run(mc.arm("panda"), repeat)]
    runs += [whole_run(random_dh(n, seed=24 + n), repeat) for n in joints]
    return runs


def format_headline(runs):
    """The runs as text: the Panda's ratio, then a Markdown table against n."""
    p = runs[0]
    lines = [f"law (a), 10 s on the {p['arm']} at rtol 1e-8: fast engine "
             f"{p['fast_s'] * 1e3:.1f} ms, pin.rnea + pin.aba in solve_ivp "
             f"{p['baseline_s'] * 1e3:.0f} ms: ratio {p['ratio']:.3f} "
             f"(target <= 0.1); {p['nfev_fast']} / {p['nfev_baseline']} "
             f"evaluations, final states differ by "
             f"{p['final_state_diff']:.1e}", "",
             "| arm | n | fast engine, us/eval | pin in solve_ivp, us/eval "
             "| ratio |", "|---|---|---|---|---|"]
    for r in runs:
        lines.append(f"| {r['arm']} | {r['n']} | {r['fast_us']:.2f} "
                     f"| {r['baseline_us']:.1f} | {r['ratio']:.3f} |")
    return "\n".join(lines)


# ---------------------------------------------------------------------------
# The table
# ---------------------------------------------------------------------------

def _best_us(fn, number):
    fn()    # warm (compiles, caches)
    return 1e6 * min(timeit.repeat(fn, number=number, repeat=5)) / number


def table(number=2000, block_number=200):
    """One row a arm: per-evaluation costs in microseconds and their ratios.

    Parameters
    ----------
    number : int
        Calls per timing repeat (kernels, Python right-hand sides).
    block_number : int
        Calls per repeat of the (slower) block-engine right-hand side.

    Returns
    -------
    list of dict
    """
    import pinocchio as pin
    k = serial.KERNELS.get()
    rng = np.random.default_rng(7)
    rows = []
    for label, arm in arms():
        n = arm.n
        model = pin_model(pin, arm)
        data = model.createData()
        lo, hi = np.clip(arm.position_limits, -2.5, 2.5)
        q, dq = rng.uniform(lo, hi), rng.uniform(-1, 1, n)
        f = rng.uniform(-5, 5, n)
        c = arm.constants()
        out = np.empty(n)
        k.acceleration_k(c, q, dq, f, out)
        ref = pin.aba(model, data, q, dq, f)
        err = float(np.max(np.abs(out - ref)) / max(1.0, np.max(np.abs(ref))))
        assert err < 1e-9, f"{label}: pin.aba and acceleration_k differ ({err:.2g})"
        x = np.concatenate([q, dq, rng.uniform(-0.1, 0.1, n)])
        loop_mc, loop_pin = mc_rhs(arm), pin_rhs(pin, model)
        np.testing.assert_allclose(loop_mc(0.3, x), loop_pin(0.3, x),
                                   rtol=1e-9, atol=1e-9)
        row = {"arm": label, "n": n,
               "kernel": _best_us(lambda: k.acceleration_k(c, q, dq, f, out),
                                  number),
               "method": _best_us(lambda: arm.acceleration(q, dq, f), number),
               "aba": _best_us(lambda: pin.aba(model, data, q, dq, f), number),
               "py": _best_us(lambda: loop_mc(0.3, x), number),
               "pin": _best_us(lambda: loop_pin(0.3, x), number)}
        try:
            loop_jit = jit_rhs(arm)
            loop_jit(0.3, x)
            np.testing.assert_allclose(loop_jit(0.3, x), loop_pin(0.3, x),
                                       rtol=1e-9, atol=1e-9)
            row["jit"] = _best_us(lambda: loop_jit(0.3, x), number)
        except ImportError:
            row["jit"] = None
        loop_block = block_rhs(arm)
        row["block"] = _best_us(lambda: loop_block(0.3, x), block_number)
        rows.append(row)
    return rows


def format_table(rows):
    """The rows as a Markdown table (times in us, ratios to pinocchio)."""
    def r(a, b):
        return "--" if a is None else f"{a / b:.2f}"

    def us(v):
        return "--" if v is None else f"{v:.1f}"
    head = ("| arm | n | free: kernel | method | pin.aba | kernel/aba "
            "| loop (a): py | jit | block | pin | py/pin | jit/pin "
            "| block/pin |")
    lines = [head, "|" + "---|" * 13]
    for x in rows:
        lines.append(
            f"| {x['arm']} | {x['n']} | {us(x['kernel'])} | {us(x['method'])} "
            f"| {us(x['aba'])} | {r(x['kernel'], x['aba'])} | {us(x['py'])} "
            f"| {us(x['jit'])} | {us(x['block'])} | {us(x['pin'])} "
            f"| {r(x['py'], x['pin'])} | {r(x['jit'], x['pin'])} "
            f"| {r(x['block'], x['pin'])} |")
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", action="store_true", help="print the rows as JSON")
    p.add_argument("--number", type=int, default=2000,
                   help="calls per timing repeat (default 2000)")
    p.add_argument("--repeat", type=int, default=5,
                   help="interleaved rounds of whole runs (best of; "
                        "default 5)")
    p.add_argument("--no-table", action="store_true",
                   help="only the whole runs (fast engine vs pinocchio)")
    args = p.parse_args(argv)
    runs = headline(repeat=args.repeat)
    rows = [] if args.no_table else table(
        number=args.number, block_number=max(20, args.number // 10))
    if args.json:
        print(json.dumps({"runs": runs, "rows": rows}, indent=1))
        return 0
    print(format_headline(runs))
    if rows:
        print("\ncost per right-hand-side evaluation, microseconds "
              "(minimum of 5 repeats)")
        print(format_table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
