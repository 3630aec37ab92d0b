"""The fast engine's trace of a law computes the law's own floats.

Two levels: the tracer itself in plain Python (what it follows, what it
refuses and why, numpy's reference semantics, bounded work), and the
compiled forms of every registered law compared bit for bit with the law's
own code compiled by numba (no integrator, so cheap to compile).
"""

import math
import sys
import textwrap

import numpy as np
import pytest

import manipctl as mc
from manipctl.sim.fast import _arm, _codegen, _trace
from manipctl.sim.fast._kernels import HAVE_NUMBA, jit

#: The law's own code compiled as the engine compiles it (its pipeline sums
#: a small ``@`` in the order the scalar form writes out).
engine_jit = jit(cache=False)

N = 2


def python_arm():
    return _arm.scalar_model("two_link")[2]


def make_law(src, name, gains=None, states=(), rate_src=None):
    """A law from source text, in a fresh namespace (like a notebook cell)."""
    ns = {"np": np, "math": math, "mc": mc}
    code = textwrap.dedent(src)
    # inspect.getsource needs a file: linecache holds the text, as IPython does
    import linecache
    filename = f"<law {name}>"
    linecache.cache[filename] = (len(code), None, code.splitlines(True),
                                 filename)
    exec(compile(code, filename, "exec"), ns)
    fn = ns["torque"]
    law = mc.control_law(name=name, gains=gains or {"kp": 3.0, "kd": 2.0},
                         states=states)(fn)
    if "rate" in ns:
        law.rate(ns["rate"])
    return law


def traced(law):
    n, methods, arm = _arm.scalar_model("two_link")
    return _trace.trace(law, n, methods, len(arm.k))


def run_both(law, rng, k=None, args=None):
    """The law's torque and its scalar form's, in plain Python."""
    ns = traced(law).namespace()
    k = k or law.gains_tuple(law.default_gains)
    args = args or [rng.normal(size=N) for _ in range(5)]
    xc = rng.normal(size=law.n_states(N))
    arm = python_arm()
    own = np.asarray(law.torque(0.3, *args, xc, k, arm))
    scalar = np.asarray(ns["_scalar_torque"](0.3, *args, xc, k, arm))
    return own, scalar


# a helper with an early return, used by two laws below (indented as they are)
HELPER = textwrap.indent("""
def helper(s, eps):
    n2 = np.sum(s * s)
    if n2 > 1.0:
        return s / np.sqrt(n2)
    return s * (1.0 + eps)
""", " " * 8)


# -- the tracer in plain Python -----------------------------------------------

@pytest.mark.parametrize("name", ["inverse-dynamics", "lyapunov",
                                  "discontinuous", "pd-gravity",
                                  "pid-gravity", "slotine-li-adaptive"])
def test_every_builtin_law_is_traced(name):
    # the speed of the fast engine rests on this: a law that falls back to
    # its own code makes arrays on every evaluation
    form, reason = _codegen.scalar_form(mc.get_law(name))
    if not HAVE_NUMBA:
        assert form is None
        return
    assert reason is None and form is not None
    assert "np.empty" not in form.source and "np.zeros" not in form.source
    assert "arm." not in form.source.replace("arm.k[", "")  # kernels inlined


def test_trace_keeps_numpy_reference_semantics(rng):
    # b is a, so writing b[0] changes a; c is a copy made by arithmetic
    law = make_law("""
        def torque(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            a = np.zeros(2)
            b = a
            c = a * 1.0
            b[0] = k.kp * q[0]
            a[1] += 2.0
            return a + c + b
        """, "alias")
    own, scalar = run_both(law, rng)
    np.testing.assert_array_equal(own, scalar)
    assert own[1] == 4.0   # a[1] and b[1] are one entry: 2 + 0 + 2


def test_trace_control_flow(rng):
    law = make_law(HELPER + """

        def torque(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            out = np.empty(arm.n)
            for i in range(arm.n):
                out[i] = k.kp * (qd[i] - q[i])
            if t > 0.1:
                g = arm.gravity(q)
            else:
                g = np.zeros(2)
            v = helper(dq - dqd, k.kd) if q[0] > 0 else -dq
            return out + g + v + xc[:2] + max(q[1], dq[1])
        """, "flow", states=("z",))
    form = traced(law)
    # the conditions the law takes are branches of the generated code:
    # t > 0.1 (2 paths), q[0] > 0 (x2), n2 > 1 on one side (x1.5); max()
    # of two numbers is one line (numba's max), not a fork
    assert form.source.count("return (") == 6
    assert "max(q[1], dq[1])" in form.source
    ns = form.namespace()
    k = law.gains_tuple(law.default_gains)
    arm = python_arm()
    for t in (0.0, 0.3):  # both sides of t > 0.1
        for _ in range(40):
            args = [rng.normal(size=N) for _ in range(5)]
            xc = rng.normal(size=2)
            own = law.torque(t, *args, xc, k, arm)
            got = ns["_scalar_torque"](t, *args, xc, k, arm)
            np.testing.assert_array_equal(own, np.array(got))


def test_selects_are_lines_not_forks(rng):
    # np.maximum, np.clip, np.where and np.sign of traced values are numba's
    # scalar functions, one line per entry: numpy's object loops would
    # compare (fork) instead, and lose NaN's meaning
    law = make_law("""
        def torque(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            e = qd - q
            return np.clip(k.kp * e, -1.0, 1.0) + np.maximum(dq, 0.0) \\
                + np.where(q, e, dq) * np.sign(dqd)
        """, "selects")
    form = traced(law)
    assert form.source.count("return (") == 1
    for name in ("np.minimum(", "np.maximum(", "np.sign(", " if q[0] else "):
        assert name in form.source
    for _ in range(20):
        own, scalar = run_both(law, rng)
        np.testing.assert_array_equal(own, scalar)


def test_where_of_numbers_is_a_select(rng):
    # np.where of traced numbers, not arrays: numpy's loop of the select,
    # called on a value, wrote its own name into the code
    # ("np._select (vectorized)(...)"), which the check then refused
    law = make_law("""
        def torque(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            return q * np.where(q[0] > 0, q[1], 2.0) \\
                + np.where(True, dq[0], 0.0)
        """, "where-numbers")
    form = traced(law)
    assert "_select" not in form.source
    assert form.source.count(" if _v0_0 else ") == 1
    assert _trace.check(form, law, python_arm()) is None
    for _ in range(20):  # both sides of q[0] > 0
        own, scalar = run_both(law, rng)
        np.testing.assert_array_equal(own, scalar)


def test_math_with_keywords_on_constants_is_followed(rng):
    # math's stand-in took no keywords: math.isclose(..., rel_tol=...) on
    # constants made the whole law keep its own (slower) code
    law = make_law("""
        SCALE = 2.0

        def torque(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            s = 1.0 if math.isclose(SCALE, 2.0, rel_tol=1e-9) else 0.5
            return s * q + math.atan2(q[0], q[1])
        """, "math-keywords")
    assert "math.atan2(q[0], q[1])" in traced(law).source
    for _ in range(5):
        own, scalar = run_both(law, rng)
        np.testing.assert_array_equal(own, scalar)


def test_constructors_take_their_dtype_by_position(rng):
    # np.zeros(2, float) and np.full(2, v, float) passed the dtype twice
    # (by position and by the stand-in's keyword): numpy's TypeError made
    # the trace refuse the law, which kept its own (slower) code
    law = make_law("""
        def torque(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            a = np.zeros(2, float)
            a[0] = q[1]
            b = np.full(2, 0.5, np.float64)
            c = np.ones_like(q, float) * dq
            return a + b * q + c
        """, "positional-dtype")
    assert "q[1]" in traced(law).source
    own, scalar = run_both(law, rng)
    np.testing.assert_array_equal(own, scalar)


def test_a_negative_constant_keeps_its_precedence(rng):
    # written bare, (-2.0) ** x would be the code -2.0 ** x, i.e. -(2.0 ** x)
    law = make_law("""
        def torque(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            return (-2.0) ** (0.0 * q + 2.0) * q + (-1) ** 3 * dq
        """, "precedence")
    own, scalar = run_both(law, rng)
    np.testing.assert_array_equal(own, scalar)


def test_a_closure_and_its_helpers_are_traced(rng):
    # a law made by a factory (a notebook's idiom): its free variables,
    # functions included, are traced like globals
    def make(gain, shape):
        def torque(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            return gain * shape(qd - q) + arm.gravity(q)
        return torque

    def shape(e):
        return np.tanh(e) * math.cos(e[0])

    law = mc.control_law(name="closure", gains={"kp": 1.0})(make(3.0, shape))
    form = traced(law)
    assert "np.tanh(" in form.source and "math.cos(" in form.source
    own, scalar = run_both(law, rng)
    np.testing.assert_array_equal(own, scalar)


def test_trace_matrix_products(rng):
    # numpy's @ may sum with a fused multiply-add, so plain Python agrees to
    # an ulp; compiled, the trace uses the engine's own order and agrees
    # bit for bit (the adaptive law, below)
    law = make_law("""
        def torque(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            D = arm.mass(q)
            return D @ ddqd + arm.coriolis(q, dq) @ dq + (dq @ D.T) * k.kp \
                + np.linalg.norm(q) * q ** 2
        """, "products")
    for _ in range(20):
        own, scalar = run_both(law, rng)
        np.testing.assert_allclose(scalar, own, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("body, why", [
    ("return q * float(t)", "float(), int() or an index"),
    ("return q[int(t) % 2] * q", "float(), int() or an index"),
    ("q[0] = 1.0\n    return q", "read-only"),
    ("return np.linalg.solve(arm.mass(q), q)", "while tracing torque"),
    ("return q[0], q[1], q[0]", "does not return a vector of 2"),
    ("return np.outer(q, q)", "does not return a vector of 2"),
    ("return arm.params.payload * q", "while tracing torque"),
    # a conversion that would bake the traced value's text into the code
    ("return q * len(str(t))", "str() or format()"),
    ("return q * len(f'{t:.3f}')", "str() or format()"),
    # bounded work: conditions on the state fork the trace, loops run lines
    ("while t > 1:\n        t = t - 1\n    return q", "more than 32 paths"),
    ("for i in range(1000000000):\n        pass\n    return q",
     "more than 200000 lines"),
    ("while True:\n        pass", "more than 200000 lines"),
    ("s = q\n    for i in range(30000):\n        s = s + 1.0\n    return s",
     "more than 20000 operations"),
])
def test_trace_refuses_with_a_reason(body, why):
    law = make_law("def torque(t, q, dq, qd, dqd, ddqd, xc, k, arm):\n"
                   f"    {body}\n", "refused")
    with pytest.raises(_trace.Unsupported, match=why.replace(
            "(", r"\(").replace(")", r"\)")):
        traced(law)


def test_tracing_leaves_the_interpreter_as_it_found_it():
    # the line budget is a trace function: a debugger's or coverage's own
    # must be back afterwards, also after a refusal
    def mine(frame, event, arg):
        return None

    law = make_law("def torque(t, q, dq, qd, dqd, ddqd, xc, k, arm):\n"
                   "    return q * float(t)\n", "restore")
    previous = sys.gettrace()
    sys.settrace(mine)
    try:
        traced(mc.get_law("lyapunov"))
        assert sys.gettrace() is mine
        with pytest.raises(_trace.Unsupported):
            traced(law)
        assert sys.gettrace() is mine
    finally:
        sys.settrace(previous)
    # nothing of numpy or math was replaced for anyone else
    assert np.zeros(2).dtype == float and math.cos(0.0) == 1.0


def test_two_threads_trace_two_laws_at_once():
    # each thread's values record into its own trace (a sweep's workers or
    # a user's threads may compile two laws at the same time)
    import threading
    laws = [mc.get_law("lyapunov"), mc.get_law("inverse-dynamics")]
    alone = [traced(law).source for law in laws]
    barrier = threading.Barrier(2)
    got = [[], []]

    def work(i):
        barrier.wait()
        for _ in range(10):
            try:
                got[i].append(traced(laws[i]).source)
            except Exception as exc:  # noqa: BLE001 - a mixed-up trace
                got[i].append(repr(exc))

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # the threads interleave within a trace
    try:
        threads = [threading.Thread(target=work, args=(i,)) for i in (0, 1)]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
    finally:
        sys.setswitchinterval(interval)
    assert got == [[alone[0]] * 10, [alone[1]] * 10]


def test_check_catches_a_wrong_trace():
    law = mc.get_law("lyapunov")
    form = traced(law)
    assert _trace.check(form, law, python_arm()) is None
    # one operator changed: the check must see it
    bad = _trace.ScalarLaw(form.source.replace(" - ", " + ", 1), form.n,
                           form.nx)
    assert "differs" in _trace.check(bad, law, python_arm())
    # a relative change of 1e-11 in the torque is seen too (tolerance 1e-13)
    nudged = form.source.replace("return (float(", "return (1.00000000001 * "
                                 "float(", 1)
    assert nudged != form.source
    tiny = _trace.ScalarLaw(nudged, form.n, form.nx)
    assert "differs" in _trace.check(tiny, law, python_arm())


def test_a_law_the_trace_refuses_keeps_its_own_code():
    law = make_law("""
        def torque(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            e = qd - q
            return arm.gravity(q) + k.kp * e * float(t > 1.0) \\
                + k.kd * (dqd - dq)
        """, "float-law")
    form, reason = _codegen.scalar_form(law)
    assert form is None
    if not HAVE_NUMBA:
        return
    assert "float()" in reason
    # the generated module (compiled on first call) says why, and compiles
    # the law's own code; that such a module runs, and agrees with the
    # block engine, is the fallback test's below
    assert _codegen.kernels(law)._SCALAR_REASON == reason


# -- compiled: the scalar form equals the law's own code, bit for bit ---------

CASES = [  # law, gains (None: defaults)
    ("inverse-dynamics", None), ("lyapunov", None),
    ("discontinuous", None), ("discontinuous", {"eps": 0.05}),
    ("pd-gravity", None), ("pid-gravity", None),
    ("slotine-li-adaptive", None)]


@pytest.mark.skipif(not HAVE_NUMBA, reason="needs numba (the compiled forms)")
@pytest.mark.parametrize("name, gains", CASES)
def test_compiled_scalar_form_equals_the_law_bit_for_bit(name, gains, rng):
    law = mc.get_law(name)
    module = _codegen.kernels(law)
    assert module._SCALAR_REASON is None
    _codegen._make_jitable(_codegen._helpers(law))
    own_torque = engine_jit(law.torque)
    own_rate = engine_jit(law.rate_function) \
        if law.rate_function is not None else None
    values = dict(law.default_gains, **(gains or {}))
    k = law.gains_tuple(values)
    arm = _arm.TwoLinkArm(k=tuple(float(c) for c in
                                  mc.ArmParams(payload=0.3).constants()), n=2)
    nx = law.n_states(N)
    for trial in range(300):
        t = float(rng.uniform(0, 10))
        q, dq, qd, dqd, ddqd = (rng.normal(size=N) * 2 for _ in range(5))
        if trial % 10 == 0:  # on the switching surface: sigma = 0
            q, dq = qd.copy(), dqd.copy()
        xc = rng.normal(size=nx)
        args = (t, q, dq, qd, dqd, ddqd, xc, k, arm)
        want = own_torque(*args)
        got = np.array(module.law_torque(*args))
        assert np.array_equal(want, got), (trial, want - got)
        if own_rate is not None:
            want = own_rate(*args)
            got = np.array(module.law_rate(*args))
            assert np.array_equal(want, got), (trial, want - got)


@pytest.mark.slow  # compiles a law in memory twice (not cached): every run
@pytest.mark.skipif(not HAVE_NUMBA, reason="needs numba (the compiled forms)")
def test_scalar_form_refused_by_numba_falls_back_to_the_law(monkeypatch):
    # a scalar form numba cannot type (here made so on purpose) must not cost
    # the user the fast engine: the law's own code is compiled instead (the
    # path of every law the trace refuses)
    law = make_law("""
        def torque(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            return k.kp * (qd - q) + k.kd * (dqd - dq) + arm.gravity(q)
        """, "fallback-law")
    real = _codegen._scalar_lines

    def broken(scalar):
        lines = real(scalar)
        return lines[:-3] + ["law_torque = jit(cache=False)(lambda *a: "
                             "a[99])"] + lines[-2:]

    monkeypatch.setattr(_codegen, "_scalar_lines", broken)
    kw = dict(t_final=0.5, rtol=1e-9, atol=1e-11)
    res = mc.simulate(law, engine="fast", **kw)
    assert res.engine == "fast"
    assert _codegen.kernels(law)._SCALAR_REASON is not None
    # the law's own code, compiled, runs the same loop as the block engine
    block = mc.simulate(law, engine="block", **kw)
    assert np.max(np.abs(block.q - res.q)) < 1e-9


USER_STYLES = {
    "loops-and-branches": (HELPER + """

        def torque(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            out = np.empty(arm.n)
            for i in range(arm.n):
                out[i] = k.kp * (qd[i] - q[i])
            if t > 5.0:
                g = arm.gravity(q)
            else:
                g = 0.5 * arm.gravity(q)
            v = helper(dq - dqd, k.kd) if q[0] > 0 else -np.tanh(dq)
            return out + g + v + arm.mass(q) @ ddqd + xc[2:] - xc[:2]

        def rate(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            r = np.zeros(2 * arm.n)
            r[:2] = qd - q
            r[2:] = -k.kd * xc[2:] + abs(t - 3.0)
            return r
        """, ("z", "w")),
    "selects": ("""
        def torque(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            e = qd - q
            u = np.clip(k.kp * e, -3.0, 3.0) + max(dq[0], dq[1]) \\
                + np.where(e > 0.0, e, 0.5 * e) + np.sign(dqd) * abs(t - 2.0)
            return u + np.maximum(dq, -0.5) + np.tanh(dq) @ arm.mass(q)
        """, ()),
    "vector-style": ("""
        def torque(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            e, de = qd - q, dqd - dq
            D = arm.mass(q)
            tau = D @ (ddqd + k.kd * de + k.kp * e) + arm.coriolis(q, dq) @ dq
            tau += arm.gravity(q)
            return tau + np.array([math.sin(t), 0.0]) * 0.1
        """, ()),
}


@pytest.mark.skipif(not HAVE_NUMBA, reason="needs numba (the compiled forms)")
@pytest.mark.parametrize("style", sorted(USER_STYLES))
def test_compiled_trace_of_user_styles_bit_for_bit(style, rng):
    src, states = USER_STYLES[style]
    law = make_law(src, f"style-{style}", states=states)
    form, reason = _codegen.scalar_form(law)
    assert reason is None, reason
    _codegen._make_jitable(_codegen._helpers(law))
    ns = form.namespace()
    for name in form.names:  # helpers first, so callers see dispatchers
        ns[name] = engine_jit(ns[name])
    pairs = [(engine_jit(law.torque),
              ns["_scalar_torque"])]
    if law.rate_function is not None:
        pairs.append((engine_jit(law.rate_function),
                      ns["_scalar_rate"]))
    k = law.gains_tuple(law.default_gains)
    arm = _arm.TwoLinkArm(k=tuple(float(c) for c in
                                  mc.ArmParams().constants()), n=2)
    for _ in range(200):
        t = float(rng.uniform(0, 10))
        vecs = [rng.normal(size=N) for _ in range(5)]
        xc = rng.normal(size=law.n_states(N))
        for own, scalar in pairs:
            want = own(t, *vecs, xc, k, arm)
            got = np.array(scalar(t, *vecs, xc, k, arm))
            assert np.array_equal(want, got), want - got


def test_a_failing_trace_never_blocks_the_law(monkeypatch):
    # a bug in the tracer (any exception) means: the law's own code
    def boom(*args, **kwargs):
        raise KeyError("bug")

    monkeypatch.setattr(_trace, "trace", boom)
    form, reason = _codegen.scalar_form(mc.get_law("lyapunov"))
    if HAVE_NUMBA:
        assert form is None and reason.startswith("KeyError while tracing")
