"""Property-based fuzzing of the CLI argument parser and the API's numbers.

Nothing may raise anything but the documented exceptions, and no input may
execute code (``eval``/``exec`` are booby-trapped while the fuzz runs).
"""

import builtins
import contextlib
import math
import warnings

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import manipctl as mc
from manipctl.cli import main

OPTIONS = ["--law", "--gains", "--disturbance", "--t-final",
           "--initial-state", "--payload", "--sample-time"]
words = st.one_of(
    st.text(min_size=0, max_size=12),
    st.sampled_from(OPTIONS + ["inverse-dynamics", "lyapunov",
                               "discontinuous", "kd=1", "eps=0", "nan",
                               "-1", "1e308", "0", "=", ",", "__import__"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
)


@contextlib.contextmanager
def no_eval_of(texts):
    """Fail if any of `texts` reaches eval/exec/compile while active."""
    texts = [t for t in texts if len(t.strip()) >= 2]
    real = {name: getattr(builtins, name) for name in ("eval", "exec", "compile")}

    def guard(name):
        def wrapped(source, *args, **kwargs):
            code = source if isinstance(source, str) else ""
            if any(t in code for t in texts):
                raise AssertionError(f"user input reached {name}: {code!r}")
            return real[name](source, *args, **kwargs)
        return wrapped

    for name in real:
        setattr(builtins, name, guard(name))
    try:
        yield
    finally:
        for name, func in real.items():
            setattr(builtins, name, func)


@pytest.mark.timeout(900)
@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(argv=st.lists(words, max_size=8))
def test_cli_simulate_never_crashes(argv, capsys):
    # The horizon is pinned short so that accidentally valid runs are cheap.
    full = ["simulate", *argv, "--t-final", "0.02"]
    try:
        with no_eval_of(argv):
            status = main(full)
    except SystemExit as exc:  # only --help / --version exit this way
        assert exc.code == 0
        return
    out, err = capsys.readouterr()
    assert status in (0, 1, 2)
    if status == 2:
        assert len(err.strip().splitlines()) == 1
        assert "Traceback" not in err


finite_or_not = st.floats(allow_nan=True, allow_infinity=True, width=64)


@pytest.mark.timeout(900)
@settings(max_examples=80, deadline=None)
@given(kd=finite_or_not, kp=finite_or_not, ki=finite_or_not,
       d1=finite_or_not, d2=finite_or_not,
       controller=st.sampled_from(mc.CONTROLLERS))
def test_simulate_numeric_inputs(kd, kp, ki, d1, d2, controller):
    names = list(mc.DEFAULT_GAINS[controller])
    gains = dict(zip(names, (kd, kp, ki)))
    if controller == "discontinuous":
        gains["eps"] = max(abs(gains["eps"]), 0.05) \
            if math.isfinite(gains["eps"]) else gains["eps"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.ManipctlWarning)
        try:
            res = mc.simulate(controller, gains, disturbance=(d1, d2),
                              t_final=0.02, max_wall_time=20.0)
        except (ValueError, TypeError, mc.SimulationError):
            return
    assert res.t[-1] <= 0.02 + 1e-12
    assert all(math.isfinite(v) for v in res.gains.values())


@pytest.mark.timeout(900)
@settings(max_examples=60, deadline=None)
@given(values=st.lists(finite_or_not, min_size=0, max_size=12))
def test_arm_params_numeric_inputs(values):
    fields = ["m1", "m2", "I1", "I2", "l1", "l2", "lc1", "lc2", "g", "payload"]
    kwargs = dict(zip(fields, values))
    try:
        arm = mc.ArmParams(**kwargs)
    except ValueError:
        return
    # whatever is accepted gives a symmetric positive definite D
    import numpy as np
    D = mc.mass_matrix(arm, (0.3, 1.1))
    assert np.all(np.linalg.eigvalsh(D) > 0)


poly_text = st.one_of(
    st.text(max_size=40),
    st.text(alphabet="s0123456789.+-*/^() kdpij_eE", max_size=40),
    st.lists(st.sampled_from(["s", "kd", "^", "**", "*", "+", "-", "(", ")",
                              "2", "1e3", "__", "import", "os", ".", "'",
                              "lambda", "[", "]", "nan", "j"]),
             max_size=15).map("".join),
)


@pytest.mark.timeout(900)
@settings(max_examples=300, deadline=None)
@given(text=poly_text)
def test_polynomial_parser_random_text(text):
    with no_eval_of([text]):
        try:
            mc.parse_polynomial(text)
        except (ValueError, TypeError):
            pass


@pytest.mark.timeout(900)
@settings(max_examples=120, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=poly_text)
def test_cli_routh_random_text(text, capsys):
    with no_eval_of([text]):
        status = main(["routh", text])
    out, err = capsys.readouterr()
    assert status in (0, 2)
    if status == 2:
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


number_words = st.one_of(
    st.text(max_size=10),
    st.sampled_from(["1", "-1", "0", "nan", "inf", "-1+2j", "-1-2j", "1e400",
                     "--json", "--kd", "--kp", "--ki", "--poles", "(",
                     "__import__('os')"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
)


@pytest.mark.timeout(900)
@settings(max_examples=120, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(command=st.sampled_from(["errortf", "place"]),
       argv=st.lists(number_words, max_size=6))
def test_cli_errortf_and_place_never_crash(command, argv, capsys):
    try:
        with no_eval_of(argv):
            status = main([command, *argv])
    except SystemExit as exc:  # --help only
        assert exc.code == 0
        return
    out, err = capsys.readouterr()
    assert status in (0, 2)
    if status == 2:
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
