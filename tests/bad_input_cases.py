"""The table of bad inputs: every public entry point, what it must refuse.

Each row names the entry point, what is wrong, the call, the exception type
expected and a phrase its message must contain.  CLI rows give argv; they
expect exit status 2, one line on stderr and no traceback.  The docs page
"Bad input" is generated from this same table (:func:`to_markdown`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import manipctl as mc

NAN, INF = math.nan, math.inf


@dataclasses.dataclass(frozen=True)
class ApiCase:
    entry: str
    what: str
    call: Callable
    exc: type
    phrase: str


@dataclasses.dataclass(frozen=True)
class CliCase:
    entry: str
    what: str
    argv: tuple
    phrase: str


def _sim(**kw):
    kw.setdefault("t_final", 0.05)
    controller = kw.pop("controller", "inverse-dynamics")
    return lambda: mc.simulate(controller, **kw)


API_CASES = [
    # --- ArmParams -------------------------------------------------------
    ApiCase("ArmParams", "zero mass", lambda: mc.ArmParams(m1=0), ValueError,
            "m1 must be positive"),
    ApiCase("ArmParams", "negative mass", lambda: mc.ArmParams(m2=-1),
            ValueError, "m2 must be positive"),
    ApiCase("ArmParams", "zero length", lambda: mc.ArmParams(l2=0),
            ValueError, "l2 must be positive"),
    ApiCase("ArmParams", "negative length", lambda: mc.ArmParams(l1=-0.5),
            ValueError, "l1 must be positive"),
    ApiCase("ArmParams", "lc > l", lambda: mc.ArmParams(lc1=0.7), ValueError,
            "must not exceed"),
    ApiCase("ArmParams", "negative inertia (D indefinite)",
            lambda: mc.ArmParams(I2=-1.0), ValueError,
            "I2 must be non-negative"),
    ApiCase("ArmParams", "NaN", lambda: mc.ArmParams(g=NAN), ValueError,
            "must be finite"),
    ApiCase("ArmParams", "inf", lambda: mc.ArmParams(m1=INF), ValueError,
            "must be finite"),
    ApiCase("ArmParams", "huge value", lambda: mc.ArmParams(m1=1e400),
            ValueError, "must be finite"),
    ApiCase("ArmParams", "string", lambda: mc.ArmParams(m1="1"), TypeError,
            "must be a real number"),
    ApiCase("ArmParams", "negative payload",
            lambda: mc.ArmParams().with_payload(-1), ValueError,
            "payload must be non-negative"),
    # --- arm functions ----------------------------------------------------
    ApiCase("mass_matrix", "wrong shape", lambda: mc.mass_matrix(None, [1, 2, 3]),
            ValueError, "shape (2,)"),
    ApiCase("mass_matrix", "empty input", lambda: mc.mass_matrix(None, []),
            ValueError, "shape (2,)"),
    ApiCase("mass_matrix", "NaN angle", lambda: mc.mass_matrix(None, [NAN, 0]),
            ValueError, "finite"),
    ApiCase("mass_matrix", "params of wrong type",
            lambda: mc.mass_matrix({"m1": 1}, [0, 0]), TypeError, "ArmParams"),
    ApiCase("coriolis_matrix", "wrong shape",
            lambda: mc.coriolis_matrix(None, [0, 0], [[0, 0]]), ValueError,
            "shape (2,)"),
    ApiCase("gravity", "text", lambda: mc.gravity(None, "ab"), TypeError,
            "2 real numbers"),
    ApiCase("forward_dynamics", "inf torque",
            lambda: mc.forward_dynamics(None, [0, 0], [0, 0], [INF, 0]),
            ValueError, "finite"),
    ApiCase("inverse_dynamics", "wrong shape",
            lambda: mc.inverse_dynamics(None, [0, 0], [0, 0], [0]),
            ValueError, "shape (2,)"),
    ApiCase("kinetic_energy", "NaN velocity",
            lambda: mc.kinetic_energy(None, [0, 0], [NAN, 0]), ValueError,
            "finite"),
    ApiCase("forward_kinematics", "wrong rows",
            lambda: mc.forward_kinematics(None, [1, 2, 3]), ValueError,
            "2 rows"),
    # --- references -------------------------------------------------------
    ApiCase("SetPoint", "wrong length", lambda: mc.SetPoint((1,)), ValueError,
            "2 entries"),
    ApiCase("Sinusoid", "negative frequency",
            lambda: mc.Sinusoid(omega=(-1, 1)), ValueError, "non-negative"),
    ApiCase("QuinticMove", "zero duration",
            lambda: mc.QuinticMove(duration=0), ValueError, "positive"),
    ApiCase("QuinticMove", "NaN duration",
            lambda: mc.QuinticMove(duration=NAN), ValueError, "finite"),
    # --- controllers ------------------------------------------------------
    ApiCase("make_controller", "unknown controller",
            lambda: mc.make_controller("pid"), ValueError,
            "unknown controller"),
    ApiCase("make_controller", "unknown gain name",
            lambda: mc.make_controller("lyapunov", {"kp": 1}), ValueError,
            "unknown gain"),
    ApiCase("inverse_dynamics_controller", "negative gain",
            lambda: mc.inverse_dynamics_controller(kd=-1), ValueError,
            "must be positive"),
    ApiCase("inverse_dynamics_controller", "zero gain",
            lambda: mc.inverse_dynamics_controller(ki=0), ValueError,
            "must be positive"),
    ApiCase("lyapunov_controller", "NaN gain",
            lambda: mc.lyapunov_controller(lam=NAN), ValueError, "finite"),
    ApiCase("lyapunov_controller", "model of wrong type",
            lambda: mc.lyapunov_controller(model="arm"), TypeError,
            "ArmParams"),
    ApiCase("discontinuous_controller", "negative boundary layer",
            lambda: mc.discontinuous_controller(eps=-1), ValueError,
            "eps must be >= 0"),
    ApiCase("discontinuous_controller", "negative sample time",
            lambda: mc.discontinuous_controller(sample_time=-1e-3),
            ValueError, "sample_time must be positive"),
    ApiCase("discontinuous_controller", "zero sample time",
            lambda: mc.discontinuous_controller(sample_time=0), ValueError,
            "sample_time must be positive"),
    ApiCase("closed_loop", "sampled controller in a continuous loop",
            lambda: mc.closed_loop(mc.discontinuous_controller()), ValueError,
            "continuous-time controller"),
    ApiCase("closed_loop", "not a system", lambda: mc.closed_loop("pid"),
            TypeError, "NonlinearIOSystem"),
    # --- simulate ---------------------------------------------------------
    ApiCase("simulate", "unknown controller", _sim(controller="pid"),
            ValueError, "unknown controller"),
    ApiCase("simulate", "unknown gain name", _sim(gains={"kx": 1}),
            ValueError, "unknown gain"),
    ApiCase("simulate", "gain of wrong type", _sim(gains={"kd": "2"}),
            TypeError, "real number"),
    ApiCase("simulate", "t_final = 0", _sim(t_final=0), ValueError,
            "t_final must be positive"),
    ApiCase("simulate", "t_final < 0", _sim(t_final=-1), ValueError,
            "t_final must be positive"),
    ApiCase("simulate", "t_final NaN", _sim(t_final=NAN), ValueError,
            "finite"),
    ApiCase("simulate", "disturbance wrong shape",
            _sim(disturbance=(1, 2, 3)), ValueError, "2 entries"),
    ApiCase("simulate", "disturbance inf", _sim(disturbance=(INF, 0)),
            ValueError, "finite"),
    ApiCase("simulate", "disturbance empty", _sim(disturbance=()),
            ValueError, "2 entries"),
    ApiCase("simulate", "initial state wrong shape",
            _sim(initial_state=(0, 0)), ValueError, "4 entries"),
    ApiCase("simulate", "initial state beyond the state bound",
            _sim(initial_state=(1e9, 0, 0, 0)), ValueError, "state_bound"),
    ApiCase("simulate", "negative payload", _sim(payload=-1), ValueError,
            "non-negative"),
    ApiCase("simulate", "negative sample time", _sim(sample_time=-1),
            ValueError, "sample_time must be positive"),
    ApiCase("simulate", "unknown engine", _sim(engine="gpu"), ValueError,
            "unknown engine"),
    ApiCase("simulate", "non-positive rtol", _sim(rtol=0), ValueError,
            "rtol must be positive"),
    ApiCase("simulate", "non-integer work bound", _sim(max_rhs_evals=1.5),
            ValueError, "max_rhs_evals"),
    ApiCase("simulate", "t_eval beyond t_final", _sim(t_eval=[0, 1.0]),
            ValueError, "t_eval"),
    ApiCase("simulate", "reference of wrong type",
            _sim(reference=lambda t: t), TypeError, "Reference"),
    ApiCase("simulate", "work bound exceeded",
            _sim(controller="lyapunov", t_final=10, max_rhs_evals=200),
            mc.SimulationError, "max_rhs_evals"),
    ApiCase("simulate", "chattering boundary layer (stall)",
            _sim(controller="discontinuous", gains={"eps": 1e-9},
                 disturbance=(1, 0.5), t_final=10), mc.SimulationError,
            "stalled"),
    # --- linear analysis ----------------------------------------------------
    ApiCase("error_tf", "NaN gain", lambda: mc.error_tf(kd=NAN), ValueError,
            "finite"),
    ApiCase("error_tf", "gain of wrong type", lambda: mc.error_tf(kd="a"),
            TypeError, "real number"),
    ApiCase("lyapunov_tf", "q_star wrong shape",
            lambda: mc.lyapunov_tf(q_star=(1, 2, 3)), ValueError,
            "q_star must be 2 finite numbers"),
    ApiCase("final_value", "not an LTI system", lambda: mc.final_value("x"),
            TypeError, "LTI system"),
    ApiCase("harmonic_residual_check", "disturbance wrong shape",
            lambda: mc.harmonic_residual_check(disturbance=(1,)), ValueError,
            "disturbance must be 2 finite numbers"),
    ApiCase("exactness_check", "inf delta",
            lambda: mc.exactness_check(delta=(INF, 0)), ValueError,
            "delta must be 2 finite numbers"),
    ApiCase("lyapunov_check", "disturbance wrong shape",
            lambda: mc.lyapunov_check(disturbance=(1, 2, 3)), ValueError,
            "disturbance must be 2 finite numbers"),
    ApiCase("error_frequency_response", "negative frequency",
            lambda: mc.linear.error_frequency_response(omega=[-1, 2]),
            ValueError, "non-negative frequencies"),
    ApiCase("linearize_closed_loop", "law without an equilibrium model",
            lambda: mc.linear.linearize_closed_loop("discontinuous"),
            ValueError, "supports 'inverse-dynamics' and 'lyapunov'"),
    ApiCase("linearize_checked", "state of wrong size",
            lambda: mc.linear.linearize_checked(
                mc.closed_loop(mc.make_controller("lyapunov")), [0, 0]),
            ValueError, "xeq must have 6 entries"),
    ApiCase("simulate_free", "energy tolerance <= 0",
            lambda: mc.simulate_free(energy_tol=0), ValueError,
            "energy_tol must be positive"),
]


CLI_CASES = [
    CliCase("manipctl", "no command", (), "required"),
    CliCase("manipctl", "unknown command", ("fly",), "invalid choice"),
    CliCase("manipctl simulate", "unknown controller",
            ("simulate", "--controller", "pid"), "invalid choice"),
    CliCase("manipctl simulate", "gain not a number",
            ("simulate", "--gains", "kd=abc"), "must be a number"),
    CliCase("manipctl simulate", "unknown gain name",
            ("simulate", "--gains", "kp=1", "--controller", "lyapunov"),
            "unknown gain"),
    CliCase("manipctl simulate", "malformed gains",
            ("simulate", "--gains", "kd"), "name=value"),
    CliCase("manipctl simulate", "code in gains",
            ("simulate", "--gains", "kd=__import__('os').getpid()"),
            "must be a number"),
    CliCase("manipctl simulate", "negative gain",
            ("simulate", "--gains", "kd=-1"), "must be positive"),
    CliCase("manipctl simulate", "NaN gain", ("simulate", "--gains", "ki=nan"),
            "finite"),
    CliCase("manipctl simulate", "huge gain", ("simulate", "--gains", "ki=1e999"),
            "finite"),
    CliCase("manipctl simulate", "t_final = 0", ("simulate", "--t-final", "0"),
            "t_final must be positive"),
    CliCase("manipctl simulate", "t_final < 0", ("simulate", "--t-final", "-1"),
            "t_final must be positive"),
    CliCase("manipctl simulate", "one disturbance value",
            ("simulate", "--disturbance", "1"), "expected 2 arguments"),
    CliCase("manipctl simulate", "inf disturbance",
            ("simulate", "--disturbance", "inf", "0"), "finite"),
    CliCase("manipctl simulate", "bad initial state",
            ("simulate", "--initial-state", "0", "0", "0", "x"),
            "must be a number"),
    CliCase("manipctl simulate", "negative payload",
            ("simulate", "--payload", "-2"), "non-negative"),
    CliCase("manipctl simulate", "negative sample time",
            ("simulate", "--sample-time", "-0.001"),
            "sample_time must be positive"),
    CliCase("manipctl simulate", "CSV into a missing folder",
            ("simulate", "--csv", "/nonexistent-dir/x.csv"), "does not exist"),
    CliCase("manipctl simulate", "plot with unknown extension",
            ("simulate", "--plot", "figure.txt"), "extension"),
    CliCase("manipctl errortf", "negative gain", ("errortf", "--kd", "-1"),
            "must be non-negative"),
    CliCase("manipctl errortf", "NaN gain", ("errortf", "--kd", "nan"),
            "must be finite"),
    CliCase("manipctl errortf", "inf gain", ("errortf", "--kp", "inf"),
            "must be finite"),
    CliCase("manipctl errortf", "gain not a number", ("errortf", "--ki", "abc"),
            "must be a number"),
    CliCase("manipctl errortf", "empty gain", ("errortf", "--ki", ""),
            "must be a number"),
    CliCase("manipctl compare", "law with no linear model",
            ("compare", "--controller", "discontinuous"), "invalid choice"),
    CliCase("manipctl compare", "one disturbance value",
            ("compare", "--disturbance", "1"), "expected 2 arguments"),
    CliCase("manipctl compare", "unknown gain name",
            ("compare", "--gains", "kx=1"), "unknown gain"),
    CliCase("manipctl compare", "negative gain",
            ("compare", "--gains", "kd=-2"), "must be positive"),
]


def to_markdown():
    """Render the table as the docs page "Bad input" (MyST Markdown)."""
    lines = [
        "# Bad input",
        "",
        "Every public entry point refuses bad input with one clear error that "
        "says what was wrong and what is allowed.  This page is generated from "
        "the table that the test suite (`tests/test_bad_input.py`) runs, so it "
        "lists exactly what is checked.",
        "",
        f"## Python API ({len(API_CASES)} cases)",
        "",
        "| entry point | bad input | raises | message contains |",
        "|---|---|---|---|",
    ]
    for c in API_CASES:
        lines.append(f"| `{c.entry}` | {c.what} | `{c.exc.__name__}` | "
                     f"{c.phrase.replace('|', '/')} |")
    lines += [
        "",
        f"## Command line ({len(CLI_CASES)} cases)",
        "",
        "Each exits with status 2 and prints one line on stderr, never a "
        "traceback.",
        "",
        "| command | bad input | arguments | message contains |",
        "|---|---|---|---|",
    ]
    for c in CLI_CASES:
        argv = " ".join(c.argv).replace("|", "/")
        lines.append(f"| `{c.entry}` | {c.what} | `{argv}` | {c.phrase} |")
    return "\n".join(lines) + "\n"
