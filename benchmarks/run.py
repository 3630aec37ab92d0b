"""Benchmark: the package's engines against a hand-written solve_ivp loop.

Run from the repository root::

    python benchmarks/run.py            # full table (about 2-4 minutes)
    python benchmarks/run.py --quick    # controller (a) and the user law
    python benchmarks/run.py --no-compile   # without the compile-time rows

In one process it times (minimum of several repeats, after a warm-up that
loads numba's cache) the baseline of :mod:`baseline` -- a numpy right-hand
side passed to ``scipy.integrate.solve_ivp`` (RK45), written as a user
would, independent of manipctl -- and, on the same closed loops (eq. 22
reference, 10 s, from rest, d = 0):

* ``naive``: python-control's generic ``ct.interconnect`` of the same blocks,
  integrated the same way (for comparison only);
* ``block``: ``simulate(engine='block')``, the lean block diagram;
* ``fast``: ``simulate(engine='fast')``, the compiled engine;
* ``batch``: :func:`manipctl.sim.batch.sweep` of 1000 gain sets, per simulation.

The rows are the paper's three laws and a *user's law*: PID plus gravity
compensation written in the contract form in this file (not registered, so
the fast engine compiles it in memory on every run of the benchmark), timed
against its own numpy + ``solve_ivp`` baseline.  Targets: the fast engine at
most 0.01 x the baseline for the paper's laws and 0.05 x for the user law;
a closing block prints each ratio against its target.

It checks that they agree (max abs state difference on the output grid) and
prints times and ratios to the baseline.  Next to the user law's ratio it
prints its compile times (:mod:`compile_time`: the law in a file, an empty
private ``MANIPCTL_CACHE_DIR``, each in a fresh process: a new law with the
integrator cached, warm, and the first ever with nothing compiled) against
the targets of 3 s for a new law and 0.3 s warm, and what a compile costs in
block-engine right-hand-side evaluations (the constants of
``engine='auto'``).  The last line is::

    ratios: block=R1 fast=R2 batch=R3

for one 10 s simulation of controller (a) at rtol 1e-8, atol 1e-10.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import control as ct  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

import manipctl as mc  # noqa: E402
from manipctl.sim import batch  # noqa: E402
from baseline import run_baseline  # noqa: E402
from compile_time import compile_times, report  # noqa: E402

TOLERANCES = {"tight": (1e-8, 1e-10), "scipy-default": (1e-3, 1e-6)}


# A user's law, written in the contract form (not registered; compiled by
# the fast engine like any other law).
@mc.control_law(name="user-pid-gravity",
                gains={"kp": 100.0, "kd": 20.0, "ki": 5.0}, states=("z",))
def user_pid_gravity(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    """PID plus gravity compensation: the contract example."""
    return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq) + k.ki * xc


@user_pid_gravity.rate
def _(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    return qd - q


CASES = [  # label, controller, gains, baseline code, sweep gains, fast limit
    ("(a) inverse-dynamics", "inverse-dynamics", None, "a", "kp", 0.01),
    ("(b) lyapunov", "lyapunov", None, "b", "kd", 0.01),
    ("(c) eps=0.05", "discontinuous", {"eps": 0.05}, "c", "kd", 0.01),
    ("user PID + gravity", user_pid_gravity, None, "pid", "kp", 0.05),
]
SWEEP_RANGES = {"kp": (18.0, 24.0), "kd": (1.5, 2.5)}


def best_of(fn, repeats):
    """Minimum wall time of `repeats` calls of `fn` and its last result.

    Parameters
    ----------
    fn : callable
        Called without arguments.
    repeats : int
        Number of timed calls.

    Returns
    -------
    seconds : float
    result : object
    """
    best, result = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return best, result


def loop_time(controller, gains, repeats, **kw):
    """Minimum time of the fast engine's compiled loop alone for one run.

    Parameters
    ----------
    controller : str or ControlLaw
        Controller name or law.
    gains : dict or None
        Gain overrides.
    repeats : int
        Number of timed calls.
    **kw
        Scenario settings (``rtol``, ``atol``, ``t_final``, ...).

    Returns
    -------
    float
        Seconds.
    """
    sc = mc.make_scenario(controller, gains, **kw)
    layout = mc.sim.fast.Layout(sc)
    module = mc.sim.fast.compile_law(sc)

    def kernel_only():
        mc.sim.fast.solve_packed(
            module, sc.sampled, layout.pack(sc), layout.L, sc.x0,
            sc.t_final, sc.sample_time, sc.t_eval, sc.rtol, sc.atol,
            sc.state_bound, sc.max_rhs_evals, sc.max_wall_time)

    return best_of(kernel_only, repeats)[0]


def run_naive(controller, gains, rtol, atol):
    """The same loop through python-control's generic interconnect.

    Parameters
    ----------
    controller : str or ControlLaw
        Controller name or law.
    gains : dict or None
        Gain overrides.
    rtol, atol : float
        Tolerances.

    Returns
    -------
    t : ndarray
    x : ndarray, shape (k, N)
    """
    ctrl = mc.get_law(controller).system(gains)
    sys_ = ct.interconnect(
        [mc.reference_system(), mc.arm_system(), ctrl],
        inputs=["d[0]", "d[1]"],
        outputs=["q[0]", "q[1]", "dq[0]", "dq[1]", "qd[0]", "qd[1]",
                 "dqd[0]", "dqd[1]", "tau[0]", "tau[1]"])
    sys_._update_params(None)
    d = np.zeros(2)
    t_eval = np.append(np.arange(1000) / 100.0, 10.0)
    sol = solve_ivp(lambda t, x: sys_._rhs(t, x, d), (0.0, 10.0),
                    np.zeros(sys_.nstates), t_eval=t_eval, rtol=rtol,
                    atol=atol)
    np.array([sys_._out(t, x, d) for t, x in zip(sol.t, sol.y.T)])
    return sol.t, sol.y


def states(res):
    """Stack a SimulationResult's states (arm, then controller).

    Parameters
    ----------
    res : SimulationResult
        A result.

    Returns
    -------
    ndarray, shape (k, N)
    """
    return np.vstack([res.q, res.dq, res.controller_states])


def main(argv=None):
    """Run the benchmark and print the table.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status (0; 1 if an agreement check failed).
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="controller (a) and the user law at the tight "
                        "tolerance only")
    parser.add_argument("--batch-size", type=int, default=1000,
                        help="gain sets in the batch sweep (default 1000)")
    parser.add_argument("--planar", action="store_true",
                        help="also the n-link rows of planar_bench.py: "
                        "generation time for n = 6, fast cost per n, n = 3 "
                        "against its numpy + solve_ivp baseline")
    parser.add_argument("--no-compile", action="store_true",
                        help="skip the cold and warm compile time of a user "
                        "law (two fresh processes, about a minute)")
    args = parser.parse_args(argv)
    quick = args.quick
    rep_slow, rep_fast = (3, 10) if quick else (5, 20)
    rep_batch = 5

    t0 = time.perf_counter()
    mc.simulate(engine="fast", t_final=0.05)        # load numba's cache
    batch.sweep(gains={"kp": [21.0, 22.0]}, t_final=0.05, progress=False)
    print(f"warm-up (numba cache load or first compile): "
          f"{time.perf_counter() - t0:.2f} s")
    print(f"numba: {mc.sim.fast.HAVE_NUMBA}, "
          f"python-control {ct.__version__}, cores {os.cpu_count()}")

    cases = CASES[:1] + CASES[-1:] if quick else CASES
    tols = {"tight": TOLERANCES["tight"]} if quick else TOLERANCES
    t0 = time.perf_counter()
    mc.simulate(user_pid_gravity, engine="fast", t_final=0.05)
    print(f"user law compiled (in memory, defined in __main__): "
          f"{time.perf_counter() - t0:.1f} s")
    header = (f"{'closed loop':22s} {'tol':14s} {'baseline':>9s} "
              f"{'naive':>7s} {'block':>7s} {'fast':>7s} {'batch':>8s}   "
              f"{'dx block':>8s} {'dx fast':>8s} {'dx batch':>8s}")
    print()
    print("times in ms per 10 s simulation; ratios = time / baseline")
    print(header)
    print("-" * len(header))
    ok = True
    headline = None
    fast_ratios = []
    loops = []
    for label, controller, gains, code, sweep_gain, limit in cases:
        sweep_gains = dict(gains or {})
        lo, hi = SWEEP_RANGES[sweep_gain]
        sweep_gains[sweep_gain] = np.linspace(lo, hi, args.batch_size)
        if controller is user_pid_gravity:
            sweep_gains["kp"] = np.linspace(90.0, 110.0, args.batch_size)
        for tname, (rtol, atol) in tols.items():
            tb, (tt, xb, _) = best_of(
                lambda: run_baseline(rtol=rtol, atol=atol, controller=code),
                rep_slow)
            tn, _ = best_of(lambda: run_naive(controller, gains, rtol, atol),
                            max(1, rep_slow - 2))
            tk, rb = best_of(lambda: mc.simulate(
                controller, gains, rtol=rtol, atol=atol), rep_slow)
            tf, rf = best_of(lambda: mc.simulate(
                controller, gains, rtol=rtol, atol=atol, engine="fast"),
                rep_fast)
            ts, rs = best_of(lambda: batch.sweep(
                controller, gains=sweep_gains, rtol=rtol, atol=atol,
                progress=False), rep_batch)
            tper = ts / args.batch_size
            # agreement: engines vs baseline; batch run vs individual run
            dxb = np.max(np.abs(states(rb) - xb))
            dxf = np.max(np.abs(states(rf) - xb))
            i = args.batch_size // 2
            g_i = {k: float(v[i]) for k, v in rs.gains.items()}
            single = mc.simulate(controller, g_i, rtol=rtol, atol=atol,
                                 engine="fast")
            dxs = np.max(np.abs(states(single) - rs.x[i]))
            tol_limit = 1e-6 if tname == "tight" else 1e-2
            if max(dxb, dxf) > tol_limit or dxs > 1e-12:
                ok = False
            print(f"{label:22s} {tname:14s} {1e3 * tb:9.2f} "
                  f"{tn / tb:7.2f} {tk / tb:7.3f} {tf / tb:7.4f} "
                  f"{tper / tb:8.5f}   {dxb:8.1e} {dxf:8.1e} {dxs:8.1e}")
            if tname == "tight":
                fast_ratios.append((label, tf / tb, limit))
                loops.append((label, tf, loop_time(
                    controller, gains, rep_fast, rtol=rtol, atol=atol)))
            if controller == "inverse-dynamics" and tname == "tight":
                headline = (tb, tk, tf, tper)

    if not quick:
        # the exact discontinuous law: sampled loop, engines only
        tk, rb = best_of(lambda: mc.simulate("discontinuous", t_final=10.0),
                         2)
        tf, rf = best_of(lambda: mc.simulate("discontinuous", t_final=10.0,
                                             engine="fast"), 5)
        dx = np.max(np.abs(states(rb) - states(rf)))
        tloop = loop_time("discontinuous", None, 5, t_final=10.0)
        print(f"{'(c) eps=0 sampled 1ms':22s} {'tight':14s} "
              f"{'block ' + format(1e3 * tk, '.0f') + ' ms':>17s}  "
              f"fast {1e3 * tf:.1f} ms (loop {1e3 * tloop:.1f} ms) = "
              f"block/{tk / tf:.0f}   dx {dx:.1e}")

    tb, tk, tf, tper = headline
    # where each fast run's time goes: the compiled loop vs the Python around
    # it (validation, packing, the result object)
    print()
    for label, tfl, tloop in loops:
        print(f"fast {label}: {1e3 * tfl:.3f} ms = compiled loop "
              f"{1e3 * tloop:.3f} ms + Python {1e3 * (tfl - tloop):.3f} ms")
    if args.planar:
        from planar_bench import fast_table, generation_times
        gen = generation_times(6)
        print(f"planar n = 6 generation: cold {gen['cold']:.2f} s, warm "
              f"{1e3 * gen['warm']:.1f} ms")
        for row in fast_table((2, 3, 4, 6)):
            extra = (f", baseline {row['baseline_ms']:.1f} ms, ratio "
                     f"{row['ratio']:.4f} (<= 0.05)"
                     if row["ratio"] is not None else "")
            print(f"planar n = {row['n']}: fast {row['fast_ms']:.3f} ms "
                  f"(nfev {row['nfev']}){extra}")
    print()
    print(f"controller (a), rtol 1e-8, atol 1e-10: baseline {1e3 * tb:.1f} ms, "
          f"block {1e3 * tk:.1f} ms, fast {1e3 * tf:.2f} ms, "
          f"batch {1e3 * tper:.3f} ms per simulation "
          f"(fast: baseline/{tb / tf:.0f}, batch: baseline/{tb / tper:.0f})")
    print()
    print("fast engine / baseline at rtol 1e-8 (target in brackets):")
    for label, ratio, limit in fast_ratios:
        verdict = "ok" if ratio <= limit else "ABOVE TARGET"
        print(f"  {label:22s} {ratio:.4f}  (<= {limit:g})  {verdict}")
    if not args.no_compile:
        # in fresh processes with an empty private cache, so the machine's
        # own cache is neither used nor touched
        print()
        for line in report(compile_times()):
            print(line)
    if not ok:
        print("WARNING: an agreement check failed (see the dx columns)")
    print(f"ratios: block={tk / tb:.3f} fast={tf / tb:.4f} "
          f"batch={tper / tb:.5f}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
