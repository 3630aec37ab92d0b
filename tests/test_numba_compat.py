"""The numba adapter: each internal it uses, checked on numba's public behaviour.

:mod:`manipctl.sim.fast._numba_compat` holds every numba internal the
package touches (issue 23).  A test a item: if a numba release changes what
the item relies on, the test says which.  And nothing of numba is changed
for code outside the package: a user's numba function compiled in a process
that ran the fast engine computes the same floats as in a fresh one.
"""

import importlib
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from manipctl.sim.fast import _numba_compat as nc

pytestmark = pytest.mark.skipif(not nc.HAVE_NUMBA, reason="needs numba "
                                "(the adapter's numba half)")


def _loop_mv(D, v):
    """``D @ v`` summed from left to right, in Python floats (the oracle)."""
    out = []
    for i in range(D.shape[0]):
        acc = float(D[i, 0]) * float(v[0])
        for j in range(1, D.shape[1]):
            acc = acc + float(D[i, j]) * float(v[j])
        out.append(acc)
    return np.array(out)


# -- the package's small products ------------------------------------------------

@pytest.fixture(scope="module")
def products():
    def f(D, v, w):
        return D @ v, w @ D, np.dot(D, v), np.dot(w, D)
    return nc.jit(cache=False)(f)


@pytest.mark.parametrize("shape", [(2, 2), (3, 3), (2, 5), (8, 8)])
def test_small_products_sum_left_to_right(products, shape, rng):
    # the order the trace of a law writes out (numpy's @ of objects): bit
    # for bit, for @ and np.dot on either side (w @ D is D.T @ w, summed
    # the same way)
    for _ in range(50):
        D = rng.normal(size=shape)
        v, w = rng.normal(size=shape[1]), rng.normal(size=shape[0])
        mv, vm, dmv, dvm = products(D, v, w)
        for got, want in ((mv, _loop_mv(D, v)), (dmv, _loop_mv(D, v)),
                          (vm, _loop_mv(D.T, w)), (dvm, _loop_mv(D.T, w))):
            assert np.array_equal(got, want), got - want


def test_read_only_and_strided_operands_sum_the_same(rng):
    # the law's arguments are read-only views (readonly), D.T is strided
    f = nc.jit(cache=False)(lambda D, v: nc.readonly(D).T @ nc.readonly(v))
    D, v = rng.normal(size=(3, 3)), rng.normal(size=3)
    assert np.array_equal(f(D, v), _loop_mv(D.T, v))


def test_large_products_and_other_operands_are_numba_s_own(rng):
    # above SMALL entries BLAS sums (its order, so only to round-off);
    # matrix @ matrix and vector @ vector are not rewritten into loops
    f = nc.jit(cache=False)(lambda A, B, v: (A @ v, A @ B, v @ v))
    n = 9   # 81 entries > SMALL
    assert n * n > nc.SMALL
    A, B, v = rng.normal(size=(n, n)), rng.normal(size=(n, n)), \
        rng.normal(size=n)
    Av, AB, vv = f(A, B, v)
    # a dot product of 9 terms of size ~1: a few ulps of ~10
    np.testing.assert_allclose(Av, A @ v, rtol=0, atol=1e-13)
    np.testing.assert_allclose(AB, A @ B, rtol=0, atol=1e-13)
    assert abs(vv - v @ v) < 1e-13


def test_a_size_mismatch_is_numba_s_error(products):
    with pytest.raises(ValueError, match="incompatible array sizes"):
        products(np.ones((2, 3)), np.ones(2), np.ones(2))


def test_a_helper_registered_by_the_package_sums_the_same(rng):
    # a law's helper is compiled with the package's pipeline too
    def helper(D, v):
        return D @ v

    nc.register_jitable(helper)
    f = nc.jit(cache=False)(lambda D, v: helper(D, v) + 0.0)
    for _ in range(50):
        D, v = rng.normal(size=(2, 2)), rng.normal(size=2)
        assert np.array_equal(f(D, v), _loop_mv(D, v))


def test_plain_python_is_numpy():
    D, v = np.arange(4.0).reshape(2, 2), np.array([1.0, -2.0])
    assert np.array_equal(nc.small_matmul(D, v), D @ v)
    assert np.array_equal(nc.small_dot(v, D), np.dot(v, D))


# -- nothing changes for a user's own numba code ---------------------------------

_USER = textwrap.dedent("""
    import json, sys
    import numpy as np
    if sys.argv[1] == "after-fast":
        import warnings
        import manipctl as mc
        from manipctl.sim.fast import _numba_compat as nc
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = mc.simulate("lyapunov", engine="fast", t_final=0.05)
        assert res.engine == "fast", res.engine
        # and the package's products compiled in this process
        D = np.array([[1.0, 2.0], [3.0, 4.0]])
        nc.jit(cache=False)(lambda D, v: D @ v)(D, np.ones(2))
    import numba

    @numba.njit
    def user(D, v):
        return np.dot(D, v), D @ v, v @ D

    rng = np.random.default_rng(20261218)
    out = []
    for _ in range(200):
        D, v = rng.normal(size=(2, 2)), rng.normal(size=2)
        out.append([a.tobytes().hex() for a in user(D, v)])
    print(json.dumps(out))
""")


def _user_run(mode):
    env = dict(os.environ)
    proc = subprocess.run([sys.executable, "-c", _USER, mode], env=env,
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_a_user_numba_function_is_unchanged_by_the_fast_engine():
    # issue 23: the engine once replaced numba's np.dot lowering for the
    # whole process; on this machine's BLAS that changed the last bit of
    # about 40 % of these 2 x 2 products.  Bit for bit now, every one.
    fresh = _user_run("fresh")
    after = _user_run("after-fast")
    assert len(fresh) == len(after) == 200
    assert fresh == after


# -- the intrinsics ---------------------------------------------------------------

def test_unowned_is_the_same_memory(rng):
    # no copy: a write through the unowned view is the caller's array
    @nc.jit(cache=False)
    def f(a):
        b = nc.unowned(a)
        b[0] = 5.0
        return b.sum()

    a = rng.normal(size=4)
    total = f(a)
    assert a[0] == 5.0
    assert total == np.sum(a)   # both sum from the first entry on


def test_readonly_refuses_a_write_at_compile_time(rng):
    @nc.jit(cache=False)
    def reads(a):
        return nc.readonly(a)[1] * 2.0

    a = rng.normal(size=3)
    assert reads(a) == a[1] * 2.0

    @nc.jit(cache=False)
    def writes(a):
        b = nc.readonly(a)
        b[0] = 1.0
        return b[0]

    with pytest.raises(nc.typing_errors()) as info:
        writes(a)
    assert nc.readonly_write(info.value) == "setitem"
    assert a[0] != 1.0

    @nc.jit(cache=False)
    def fills(a):
        nc.readonly(a).fill(0.0)

    with pytest.raises(nc.typing_errors()) as info:
        fills(a)
    assert nc.readonly_write(info.value) is not None
    # any other typing error is not a write
    assert nc.readonly_write(ValueError("x")) is None


# -- numba's errors and cache -----------------------------------------------------

def test_first_line_of_a_real_typing_error():
    @nc.jit(cache=False)
    def bad(a):
        return a.no_such_attribute

    with pytest.raises(nc.typing_errors()) as info:
        bad(np.ones(2))
    line = nc.first_line(info.value)
    assert "Unknown attribute 'no_such_attribute'" in line, line
    assert "\n" not in line and "\x1b" not in line


def test_typing_errors_are_numba_s():
    import numba.core.errors as errors
    assert issubclass(errors.TypingError, nc.typing_errors())


def test_cached_on_disk_sees_numba_s_index(tmp_path, monkeypatch):
    # a function with cache=True gets an index file once it has compiled
    (tmp_path / "nc_cached_mod.py").write_text(textwrap.dedent("""
        import numba

        @numba.njit(cache=True)
        def f(x):
            return x + 1.0

        @numba.njit
        def g(x):
            return x + 2.0
        """))
    monkeypatch.syspath_prepend(str(tmp_path))
    mod = importlib.import_module("nc_cached_mod")
    try:
        assert not nc.cached_on_disk(mod.f)
        assert mod.f(1.0) == 2.0 and mod.g(1.0) == 3.0
        assert nc.cached_on_disk(mod.f)
        assert not nc.cached_on_disk(mod.g)   # compiled in memory only
    finally:
        sys.modules.pop("nc_cached_mod", None)


# -- the law as a first-class function -------------------------------------------

def test_law_function_type_is_numba_s_function_type():
    from numba.core import types
    ftype = nc.law_function_type(types.float64)
    assert isinstance(ftype, types.FunctionType)
    sig = ftype.signature
    assert sig.return_type == types.int64 and len(sig.args) == 12
    assert sig.args[8] == types.float64          # the arm's type, as given
    assert sig.args[11] == types.boolean


def test_call_with_function_compiles_the_caller_once_for_every_function():
    # numba's public first-class functions: the caller compiled once for
    # the function type serves any function compiled for its signature
    # (called directly, numba would compile the caller again per function)
    import numba
    from numba.core import types
    ftype = types.FunctionType(types.float64(types.float64))

    @numba.njit
    def twice(f, x):
        return f(f(x))

    @numba.njit
    def plus_one(x):
        return x + 1.0

    @numba.njit
    def square(x):
        return x * x

    assert nc.call_with_function(twice, ftype, plus_one, (3.0,)) == 5.0
    assert nc.call_with_function(twice, ftype, square, (3.0,)) == 81.0
    assert len(twice.signatures) == 1
    assert isinstance(twice.signatures[0][0], types.FunctionType)
    # each function was compiled for the type's signature, once
    assert plus_one.signatures == square.signatures == [(types.float64,)]


def test_fingerprints_tell_apart_what_numba_types_apart():
    # call_with_function finds the caller's overload by numba's fingerprints
    # of the arguments: values numba types differently must differ
    import numba
    a = np.zeros(3)
    frozen = a.copy()
    frozen.setflags(write=False)
    values = (a, frozen, a[::2], np.zeros((3, 1)), np.zeros(3, np.int64),
              1.0, 1, True)
    assert len({numba.typeof(v) for v in values}) == len(values)
    assert len({nc._fingerprint(v) for v in values}) == len(values)
    # and equal types, equal fingerprints
    assert nc._fingerprint(np.ones(3)) == nc._fingerprint(a)


# -- finish_compiles_at_exit ------------------------------------------------------

def test_numba_compiles_holding_its_global_compiler_lock():
    # The item relies on numba compiling under
    # numba.core.compiler_lock.global_compiler_lock: a typing callback, run
    # during the compile, sees the lock owned by the compiling thread.
    import numba
    from numba.core.compiler_lock import global_compiler_lock
    from numba.extending import overload

    seen = []

    def probe(x):
        return x

    @overload(probe)
    def _probe(x):
        seen.append(global_compiler_lock.is_locked())
        return lambda x: x + 1.0

    @numba.njit(cache=False)
    def caller(x):
        return probe(x)

    assert not global_compiler_lock.is_locked()
    assert caller(1.0) == 2.0
    assert seen and all(seen)


EXIT_CHILD = textwrap.dedent('''
    import sys, threading, time
    from numba.core.compiler_lock import global_compiler_lock
    import manipctl.sim.fast  # the engine registers the handler itself
    from manipctl.sim.fast import _numba_compat as nc

    held = threading.Event()

    def compile_stand_in(path):
        # what a compile in the engine's daemon worker does: hold the lock
        with global_compiler_lock:
            held.set()
            time.sleep(3.0)
            with open(path, "w") as fh:
                fh.write("finished")

    threading.Thread(target=compile_stand_in, args=(sys.argv[1],),
                     daemon=True).start()
    held.wait()
    sys.exit(130)
''')


@pytest.mark.parametrize("registered", [True, False])
def test_exit_waits_for_a_compile_in_a_daemon_thread(tmp_path, registered):
    # Regression: a Ctrl-C during a sweep's compile ended in SIGABRT (LLVM's
    # state destroyed under the compiling thread at exit) instead of 130.
    # With the handler (registered by importing the engine) the exit waits
    # for the compile: the file is written before the process ends.  The
    # control: with the handler taken away the daemon dies mid-compile.
    code = EXIT_CHILD if registered else EXIT_CHILD.replace(
        "\nheld = threading.Event()",
        "\nimport atexit\natexit.unregister(nc._wait_for_compiles)\n"
        "held = threading.Event()")
    assert code != EXIT_CHILD or registered
    marker = tmp_path / "finished"
    proc = subprocess.run([sys.executable, "-c", code, str(marker)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 130, proc.stderr
    assert marker.exists() == registered
