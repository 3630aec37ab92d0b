"""The table of bad inputs: every public entry point, what it must refuse.

Each row names the entry point, what is wrong, the call, the exception type
expected and a phrase its message must contain.  CLI rows give argv; they
expect exit status 2, one line on stderr and no traceback.  The docs page
"Bad input" is generated from this same table (:func:`to_markdown`).
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Callable

import numpy as np

import manipctl as mc

NAN, INF = math.nan, math.inf
#: Folder of the tuning files the `manipctl tune` rows read (issue 26).
_TUNE_DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "")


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


def _UJ(name, kind, parent, child):
    """One URDF joint element."""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{child}"/><axis xyz="0 0 1"/></joint>')


def _urdf(*joints, bare=None, ixy="0", dtd=""):
    """`arm_from_urdf` on a temporary file (removed after), links base, a,
    b, c, joints base-a-b plus `joints`; link `bare` has no <inertial>, link
    c the product of inertia `ixy`."""
    import os
    import tempfile
    links = "".join(
        f'<link name="{n}"/>' if n == bare else
        f'<link name="{n}"><inertial><mass value="1"/><inertia ixx="0.1" '
        f'ixy="{ixy if n == "c" else 0}" ixz="0" iyy="0.1" iyz="0" '
        'izz="0.1"/></inertial></link>' for n in ("base", "a", "b", "c"))
    chain = _UJ("j1", "revolute", "base", "a") + _UJ("j2", "revolute", "a", "b")
    fd, path = tempfile.mkstemp(suffix=".urdf")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(f'{dtd}<robot name="bad">{links}{chain}{"".join(joints)}'
                     '</robot>')
        return mc.arm_from_urdf(path)
    finally:
        os.unlink(path)


def _contract_law(kind):
    """A law breaking the contract (issue 22): `short` torque, or `writes`."""
    @mc.control_law(name=f"bad-input-{kind}", gains={"kp": 100.0})
    def law(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        if kind == "writes":
            qd[0] = 99.0
        tau = arm.gravity(q) + k.kp * (qd - q)
        return tau[:1] if kind == "short" else tau
    return law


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
            "shape (2,) or (2, N)"),
    ApiCase("forward_kinematics", "a scalar",
            lambda: mc.forward_kinematics(None, 5), ValueError,
            "shape (2,) or (2, N)"),
    ApiCase("forward_kinematics", "NaN angle",
            lambda: mc.forward_kinematics(None, [NAN, 0]), ValueError,
            "finite"),
    ApiCase("potential_energy", "wrong shape",
            lambda: mc.potential_energy(None, [0]), ValueError, "shape (2,)"),
    ApiCase("total_energy", "wrong shape",
            lambda: mc.total_energy(None, [0, 0], [1]), ValueError,
            "shape (2,)"),
    ApiCase("ArmParams.with_payload", "text",
            lambda: mc.ArmParams().with_payload("a"), TypeError,
            "must be a real number"),
    # --- spatial arms (issue 24) -------------------------------------------
    ApiCase("arm", "unknown robot", lambda: mc.arm("kuka"), ValueError,
            "unknown arm 'kuka'; choose from puma560, panda, ur5, planar:N"),
    ApiCase("arm", "not a name", lambda: mc.arm(3.0), TypeError,
            "arm must be a robot name"),
    ApiCase("serial_arm", "DH table of the wrong shape",
            lambda: mc.serial_arm([[0, 0, 1]], masses=[1], com=[[0, 0, 0]],
                                  inertias=[[1, 1, 1]]), ValueError,
            "rows (theta, d, a, alpha), shape (n, 4)"),
    ApiCase("serial_arm", "unknown DH convention",
            lambda: mc.serial_arm([[0, 0, 1, 0]], masses=[1], com=[[0, 0, 0]],
                                  inertias=[[1, 1, 1]], convention="craig"),
            ValueError, "convention must be one of standard, modified"),
    ApiCase("serial_arm", "motor inertia without gear ratio",
            lambda: mc.serial_arm([[0, 0, 1, 0]], masses=[1], com=[[0, 0, 0]],
                                  inertias=[[1, 1, 1]], motor_inertia=[1e-4]),
            ValueError, "needs both motor_inertia and gear_ratio"),
    ApiCase("serial_arm", "inertia tensor not positive semi-definite",
            lambda: mc.serial_arm([[0, 0, 1, 0]], masses=[1], com=[[0, 0, 0]],
                                  inertias=[[1, -1, 1]]), ValueError,
            "not positive semi-definite"),
    ApiCase("serial_arm", "a joint that moves nothing",
            lambda: mc.serial_arm([[0, 0, 1, 0]], masses=[0], com=[[0, 0, 0]],
                                  inertias=[[0, 0, 0]]), ValueError,
            "D(q) is singular at q = 0: joint 'joint1' moves no mass"),
    ApiCase("SerialArm.with_payload", "negative payload",
            lambda: mc.arm("puma560").with_payload(-1), ValueError,
            "payload must be non-negative"),
    ApiCase("arm_from_urdf", "no such file",
            lambda: mc.arm_from_urdf("/nonexistent/robot.urdf"), ValueError,
            "URDF 'robot.urdf': no such file"),
    ApiCase("arm_from_urdf", "closed loop", lambda: _urdf(
        _UJ("j3", "revolute", "a", "c"), _UJ("j4", "revolute", "b", "c")),
        ValueError, "closed loop: link 'c' is the child of joints 'j3' and 'j4'"),
    ApiCase("arm_from_urdf", "floating base", lambda: _urdf(
        _UJ("free", "floating", "c", "base")), ValueError,
        "joint 'free' is floating"),
    ApiCase("arm_from_urdf", "missing inertia", lambda: _urdf(
        _UJ("j3", "revolute", "b", "c"), bare="c"), ValueError,
        "link 'c' (moved by joint 'j3') has no <inertial>"),
    ApiCase("arm_from_urdf", "inertia tensor not positive definite",
            lambda: _urdf(_UJ("j3", "revolute", "b", "c"), ixy="0.5"),
            ValueError,
            "link 'c': inertia tensor is not positive definite"),
    ApiCase("arm_from_urdf", "unknown joint type",
            lambda: _urdf(_UJ("j3", "hinge", "b", "c")), ValueError,
        "joint 'j3' has unknown type 'hinge'"),
    ApiCase("arm_from_urdf", "link-name cycle",
            lambda: _urdf(_UJ("j3", "revolute", "b", "c"),
                          _UJ("j4", "revolute", "c", "base")), ValueError,
        "link-name cycle: base -> a -> b -> c -> base"),
    ApiCase("arm_from_urdf", "a DTD (entity expansion)",
            lambda: _urdf(dtd='<!DOCTYPE robot [<!ENTITY a "aaaa">]>'),
            ValueError,
            "has a DTD"),
    ApiCase("SerialArm.with_link_mass", "no such link",
            lambda: mc.arm("puma560").with_link_mass(7, 1.0), ValueError,
            "link must be a joint name or an index from 1 to 6"),
    ApiCase("simulate", "reference beyond a joint's position limit",
            _sim(arm=mc.arm("puma560"),
                 reference=mc.SetPoint((0, 0, 1.0, 0, 0, 0))), ValueError,
            "joint 3 (joint3) at t = 0 s has position q_d = 1 rad, above "
            "its upper limit 0.7854 rad"),
    ApiCase("simulate", "reference faster than a joint's speed limit",
            _sim(arm=mc.serial_arm([[0, 0, 0.3, 0]], masses=[1],
                                   com=[[-0.1, 0, 0]], inertias=[[0, 0, 0.01]],
                                   velocity_limits=[1.0]),
                 reference=mc.Sinusoid((0.5,), (4.0,), (0.0,), (0.0,))),
            ValueError, "speed |dq_d| = 2 rad/s, above its limit 1 rad/s"),
    ApiCase("eq6_per_joint", "delta of the wrong length",
            lambda: mc.linear.eq6_per_joint("puma560", delta=[0.1, 0.2]),
            ValueError, "delta must have 6 entries"),
    ApiCase("torque_demand", "not a simulation result",
            lambda: mc.linear.torque_demand("u"), TypeError,
            "result must be a SimulationResult"),
    # --- blocks -----------------------------------------------------------
    ApiCase("arm_system", "params of wrong type",
            lambda: mc.arm_system({"m1": 1}), TypeError, "ArmParams"),
    ApiCase("reference_system", "not a Reference",
            lambda: mc.reference_system("sin"), TypeError, "Reference"),
    ApiCase("acceleration_disturbance", "params of wrong type",
            lambda: mc.acceleration_disturbance("x"), TypeError, "ArmParams"),
    ApiCase("connection_table", "not an interconnection",
            lambda: mc.connection_table("x"), TypeError,
            "interconnected system"),
    ApiCase("draw_diagram", "not an interconnection",
            lambda: mc.draw_diagram(mc.arm_system()), TypeError,
            "InterconnectedSystem"),
    ApiCase("draw_error_loop", "law without a linear model",
            lambda: mc.draw_error_loop(mc.get_law("pd-gravity")), ValueError,
            "no linear model"),
    # --- plots ------------------------------------------------------------
    ApiCase("plot_states", "not a result", lambda: mc.plots.plot_states("x"),
            TypeError, "SimulationResult"),
    ApiCase("plot_inputs", "not a result", lambda: mc.plots.plot_inputs(None),
            TypeError, "SimulationResult"),
    ApiCase("plot_overview", "not a result", lambda: mc.plots.plot_overview(3),
            TypeError, "SimulationResult"),
    ApiCase("plot_overlay", "empty input", lambda: mc.plots.plot_overlay([]),
            ValueError, "at least one result"),
    # --- references -------------------------------------------------------
    ApiCase("SetPoint", "no joints", lambda: mc.SetPoint(()), ValueError,
            "1 to 64 entries"),
    ApiCase("Sinusoid", "lengths differ",
            lambda: mc.Sinusoid(amplitude=(1, 1, 1)), ValueError,
            "lengths must match"),
    ApiCase("simulate", "reference for another number of joints",
            _sim(reference=mc.SetPoint((1.0,))), ValueError,
            "describes 1 joints, the arm has 2"),
    ApiCase("Sinusoid", "complex amplitude",
            lambda: mc.Sinusoid(amplitude=np.array([1 + 2j, 0j])), TypeError,
            "real numbers"),
    ApiCase("Sinusoid", "negative frequency",
            lambda: mc.Sinusoid(omega=(-1, 1)), ValueError, "non-negative"),
    # the command line's text: the message names the objects the API takes
    ApiCase("simulate", "reference as the command line's text",
            _sim(reference="setpoint:target=0.5/0.2"), TypeError,
            "use mc.paper_reference(n), mc.SetPoint(target)"),
    ApiCase("QuinticMove", "zero duration",
            lambda: mc.QuinticMove(duration=0), ValueError, "positive"),
    ApiCase("QuinticMove", "NaN duration",
            lambda: mc.QuinticMove(duration=NAN), ValueError, "finite"),
    # --- controllers ------------------------------------------------------
    ApiCase("make_controller", "unknown law",
            lambda: mc.make_controller("pid"), ValueError,
            "unknown law"),
    ApiCase("make_controller", "unknown gain name",
            lambda: mc.make_controller("lyapunov", {"kp": 1}), ValueError,
            "unknown gain"),
    ApiCase("ControlLaw.system", "negative gain",
            lambda: mc.get_law("inverse-dynamics").system({"kd": -1}),
            ValueError, "must be positive"),
    ApiCase("ControlLaw.system", "zero gain",
            lambda: mc.get_law("inverse-dynamics").system({"ki": 0}),
            ValueError, "must be positive"),
    ApiCase("ControlLaw.system", "NaN gain",
            lambda: mc.get_law("lyapunov").system({"lam": NAN}), ValueError,
            "finite"),
    ApiCase("ControlLaw.system", "model of wrong type",
            lambda: mc.get_law("lyapunov").system(model="arm"), TypeError,
            "ArmParams"),
    ApiCase("ControlLaw.system", "negative boundary layer",
            lambda: mc.get_law("discontinuous").system({"eps": -1}),
            ValueError, "eps must be >= 0"),
    ApiCase("ControlLaw.system", "negative sample time",
            lambda: mc.get_law("discontinuous").system(sample_time=-1e-3),
            ValueError, "sample_time must be positive"),
    ApiCase("ControlLaw.system", "zero sample time",
            lambda: mc.get_law("discontinuous").system(sample_time=0),
            ValueError, "sample_time must be positive"),
    ApiCase("control_law", "bad law name",
            lambda: mc.control_law("My Law", gains={})(lambda *a: 0),
            ValueError, "lower-case"),
    ApiCase("control_law", "gain name not an identifier",
            lambda: mc.control_law("x", gains={"k-p": 1.0})(lambda *a: 0),
            ValueError, "identifier"),
    ApiCase("control_law", "state named like a signal",
            lambda: mc.control_law("x", gains={}, states=("q",))(lambda *a: 0),
            ValueError, "signal names"),
    ApiCase("control_law", "unit for a gain the law does not have",
            lambda: mc.control_law("x", gains={"kp": 1.0},
                                   units={"kd": "1/s"})(lambda *a: 0),
            ValueError, "not a gain of 'x'"),
    ApiCase("control_law", "units not a dict of texts",
            lambda: mc.control_law("x", gains={"kp": 1.0},
                                   units={"kp": 2})(lambda *a: 0),
            TypeError, "dict of gain name -> unit text"),
    ApiCase("control_law", "negative default gain",
            lambda: mc.control_law("x", gains={"kp": -1.0})(lambda *a: 0),
            ValueError, "must be positive"),
    ApiCase("control_law", "linear model naming an unknown gain",
            lambda: mc.control_law("x", gains={"kp": 1.0}, linear=mc.LinearErrorModel(
                numerator=("1",), denominator=("1", "kq")))(lambda *a: 0),
            ValueError, "which is not a gain"),
    ApiCase("control_law", "code in a linear-model coefficient",
            lambda: mc.control_law("x", gains={"kp": 1.0}, linear=mc.LinearErrorModel(
                numerator=("1",), denominator=("1", "__import__('os')")))(lambda *a: 0),
            ValueError, "only numbers, gain names"),
    ApiCase("control_law", "integrates a state it does not have",
            lambda: mc.control_law("x", gains={"kp": 1.0}, states=("z",),
                                   integrates=("w",))(lambda *a: 0),
            ValueError, "integrates names 'w'"),
    ApiCase("get_law", "not a law", lambda: mc.get_law(3.5), TypeError,
            "law name"),
    ApiCase("get_law", "missing file", lambda: mc.get_law("nofile.py:law"),
            ValueError, "no file"),
    ApiCase("get_law", "missing module",
            lambda: mc.get_law("no_such_pkg.laws:law"), ValueError,
            "cannot import"),
    ApiCase("closed_loop", "sampled controller in a continuous loop",
            lambda: mc.closed_loop(mc.make_controller("discontinuous")),
            ValueError, "continuous-time controller"),
    ApiCase("closed_loop", "not a system", lambda: mc.closed_loop("pid"),
            TypeError, "NonlinearIOSystem"),
    # --- simulate ---------------------------------------------------------
    ApiCase("simulate", "unknown law", _sim(controller="pid"),
            ValueError, "unknown law"),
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
    ApiCase("simulate", "huge disturbance", _sim(disturbance=(1e308, 0)),
            ValueError, "too large"),
    ApiCase("simulate", "huge gain", _sim(gains={"kd": 1e308}), ValueError,
            "too large"),
    ApiCase("simulate", "huge horizon", _sim(t_final=1e300), ValueError,
            "t_final = 1e+300 is too large"),
    ApiCase("simulate", "huge payload", _sim(payload=1e9), ValueError,
            "too large"),
    ApiCase("ArmParams", "huge mass", lambda: mc.ArmParams(m1=1e300),
            ValueError, "too large"),
    ApiCase("simulate", "sample time far too short",
            _sim(controller="discontinuous", sample_time=1e-300), ValueError,
            "sample_time = 1e-300 s is too short"),
    ApiCase("simulate", "more samples than the work bound",
            _sim(controller="discontinuous", sample_time=1e-5, t_final=100,
                 max_rhs_evals=1000), ValueError, "exceed max_rhs_evals"),
    ApiCase("simulate", "horizon too long for the default output grid",
            _sim(t_final=1e5), ValueError, "pass a coarser t_eval"),
    ApiCase("Sinusoid", "absurd frequency",
            lambda: mc.Sinusoid(omega=(1e300, 1e300)), ValueError,
            "too large"),
    ApiCase("QuinticMove", "vanishing duration",
            lambda: mc.QuinticMove(duration=1e-300), ValueError,
            "too short"),
    ApiCase("sweep", "empty batch",
            lambda: mc.sweep("inverse-dynamics", gains={"kp": []}),
            ValueError, "at least one run"),
    ApiCase("sweep", "payload beyond the limit",
            lambda: mc.sweep("inverse-dynamics", payloads=[0, 5e5]),
            ValueError, "too large"),
    ApiCase("sweep", "negative window", lambda: mc.sweep("lyapunov", last=-1),
            ValueError, "last must be positive"),
    ApiCase("sweep", "memory beyond the bound",
            lambda: mc.sweep("inverse-dynamics",
                             gains={"kp": [21.0] * 2000}, t_final=9000.0),
            ValueError, "GiB of trajectories"),
    ApiCase("simulate", "work bound exceeded",
            _sim(controller="lyapunov", t_final=10, max_rhs_evals=200),
            mc.SimulationError, "max_rhs_evals"),
    ApiCase("simulate", "chattering boundary layer (stall)",
            _sim(controller="discontinuous", gains={"eps": 1e-9},
                 disturbance=(1, 0.5), t_final=10), mc.SimulationError,
            "stalled"),
    ApiCase("simulate", "law on an arm it does not support",
            _sim(controller="slotine-li-adaptive", arm=mc.planar_arm(3)),
            ValueError, "supports 2-joint planar arms only, not a 3-joint arm"),
    # issue 25: digital control
    ApiCase("simulate", "sample time longer than the run",
            _sim(sample_time=1.0, t_final=0.5), ValueError,
            "is longer than the run"),
    ApiCase("simulate", "NaN sample time", _sim(sample_time=NAN), ValueError,
            "sample_time must be finite"),
    ApiCase("simulate", "delay without a sample time", _sim(delay=True),
            ValueError, "delay=True needs a sampled controller"),
    ApiCase("simulate", "delay that is not a bool", _sim(delay="yes",
                                                         sample_time=0.01),
            TypeError, "delay must be True or False"),
    # issue 25: actuators and friction
    ApiCase("Actuator", "negative torque limit",
            lambda: mc.Actuator(torque_limit=-1.0), ValueError,
            "torque_limit must be positive and finite"),
    ApiCase("Actuator", "NaN torque limit",
            lambda: mc.Actuator(torque_limit=(5.0, NAN)), ValueError,
            "torque_limit must be positive and finite"),
    ApiCase("simulate", "torque limits of the wrong count",
            _sim(actuator=mc.Actuator(torque_limit=(1, 2, 3))), ValueError,
            "one number or 2"),
    ApiCase("Friction", "negative Coulomb friction",
            lambda: mc.Friction(coulomb=-1.0), ValueError, "non-negative"),
    ApiCase("Friction", "zero tanh width",
            lambda: mc.Friction(width=0.0), ValueError,
            "friction width must be positive"),
    ApiCase("simulate", "friction that is not a Friction",
            _sim(friction={"viscous": 1.0}), TypeError, "manipctl.Friction"),
    ApiCase("simulate", "anti-windup without a torque limit",
            _sim(anti_windup=mc.AntiWindup()), ValueError,
            "anti_windup needs a torque limit"),
    ApiCase("simulate", "anti-windup for a law without integral states",
            _sim(controller="pd-gravity", anti_windup=mc.AntiWindup(),
                 actuator=mc.Actuator(torque_limit=5.0)), ValueError,
            "declares none (integrates=(...))"),
    # issue 25: sensors
    ApiCase("Sensors", "zero counts per revolution",
            lambda: mc.Sensors(quantization=0), ValueError,
            "positive counts per revolution"),
    ApiCase("Sensors", "NaN noise", lambda: mc.Sensors(noise=NAN),
            ValueError, "must be finite"),
    ApiCase("Sensors", "negative noise std", lambda: mc.Sensors(noise=-1e-3),
            ValueError, "non-negative"),
    ApiCase("Sensors", "negative seed", lambda: mc.Sensors(seed=-1),
            ValueError, "seed must be from 0"),
    ApiCase("Sensors", "unknown velocity mode",
            lambda: mc.Sensors(velocity="guessed"), ValueError,
            "velocity must be one of"),
    ApiCase("simulate", "sensors without a sample time",
            _sim(sensors=mc.Sensors(noise=1e-3)), ValueError,
            "give a sample_time"),
    ApiCase("sweep", "sensors in a sweep's compiled kernel",
            lambda: mc.sweep("inverse-dynamics", t_final=0.1,
                             sample_time=0.01, progress=False,
                             sensors=mc.Sensors(noise=1e-3)),
            ValueError, "a sweep runs no sensors"),
    ApiCase("AntiWindup", "negative back-calculation gain",
            lambda: mc.AntiWindup(kaw=-1.0), ValueError, "kaw must be positive"),
    ApiCase("Actuator", "negative rate limit",
            lambda: mc.Actuator(rate_limit=-10.0), ValueError,
            "rate_limit must be positive and finite"),
    ApiCase("Actuator", "NaN rate limit",
            lambda: mc.Actuator(rate_limit=(50.0, NAN)), ValueError,
            "rate_limit must be positive and finite"),
    ApiCase("Actuator", "negative torque lag",
            lambda: mc.Actuator(torque_lag=-0.01), ValueError,
            "torque_lag must be positive and finite"),
    ApiCase("Actuator", "NaN torque lag",
            lambda: mc.Actuator(torque_lag=NAN), ValueError,
            "torque_lag must be positive and finite"),
    ApiCase("Actuator", "torque lag too short for the solver",
            lambda: mc.Actuator(torque_lag=1e-9), ValueError,
            "torque_lag = 1e-09 s is too short"),
    ApiCase("simulate", "rate limits of the wrong count",
            _sim(actuator=mc.Actuator(rate_limit=(1, 2, 3))), ValueError,
            "one number or 2"),
    # --- linear analysis ----------------------------------------------------
    ApiCase("error_tf", "NaN gain", lambda: mc.error_tf(kd=NAN), ValueError,
            "finite"),
    ApiCase("error_tf", "gain of wrong type", lambda: mc.error_tf(kd="a"),
            TypeError, "real number"),
    ApiCase("error_tf_mimo", "inf gain",
            lambda: mc.error_tf_mimo(kd=INF), ValueError, "finite"),
    ApiCase("error_ss", "gain of wrong type", lambda: mc.error_ss(kp="x"),
            TypeError, "real number"),
    ApiCase("error_step_response", "NaN gain",
            lambda: mc.linear.error_step_response(kd=NAN), ValueError,
            "finite"),
    ApiCase("lyapunov_linear_model", "negative gain",
            lambda: mc.lyapunov_linear_model(kd=-1), ValueError,
            "must be positive"),
    ApiCase("predict_residual", "disturbance wrong shape",
            lambda: mc.predict_residual(disturbance=(1, 2, 3)), ValueError,
            "disturbance must be 2 finite numbers"),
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
    ApiCase("sampled_error_ss", "zero sample time",
            lambda: mc.linear.sampled_error_ss(sample_time=0), ValueError,
            "sample_time must be positive"),
    ApiCase("max_stable_sample_time", "unstable continuous loop",
            lambda: mc.linear.max_stable_sample_time(kd=1, kp=1, ki=5),
            ValueError, "no sample time is stable"),
    ApiCase("saturation_map", "negative torque limit",
            lambda: mc.linear.saturation_map(-1.0, t_final=1.0), ValueError,
            "torque_limit must be positive"),
    ApiCase("saturation_map", "decreasing disturbance scales",
            lambda: mc.linear.saturation_map(20.0, d_scales=(5, 1), t_final=1.0),
            ValueError, "d_scales must be increasing"),
    ApiCase("predicted_torque", "law without a linear model",
            lambda: mc.linear.predicted_torque("discontinuous", t_final=1.0),
            ValueError, "declares no linear error model"),
    ApiCase("friction_bound", "friction given as a dict",
            lambda: mc.linear.friction_bound({"coulomb": 1.0}), TypeError,
            "friction must be a manipctl.Friction"),
    ApiCase("reversal_prediction", "unstable gains",
            lambda: mc.linear.reversal_prediction(
                mc.Friction(coulomb=1.0), gains={"kd": 1, "kp": 1, "ki": 5},
                t_final=1.0), ValueError, "not stable at these gains"),
    # --- gain design ------------------------------------------------------
    ApiCase("routh_array", "empty input", lambda: mc.routh_array([]),
            ValueError, "zero polynomial"),
    ApiCase("routh_array", "NaN coefficient",
            lambda: mc.routh_array([1, NAN]), ValueError, "not finite"),
    ApiCase("routh_array", "unbalanced parentheses",
            lambda: mc.routh_array("s^3 + (2"), ValueError,
            "unbalanced parentheses"),
    ApiCase("routh_array", "code instead of a polynomial",
            lambda: mc.routh_array("__import__('os')"), ValueError,
            "may not contain '__'"),
    ApiCase("routh_array", "object of wrong type",
            lambda: mc.routh_array(object()), TypeError, "unsupported type"),
    ApiCase("parse_polynomial", "'inf' as a coefficient",
            lambda: mc.parse_polynomial("s^2 + inf*s"), ValueError,
            "not a finite number"),
    ApiCase("parse_polynomial", "huge exponent",
            lambda: mc.parse_polynomial("s^100000"), ValueError,
            "outside 0..64"),
    ApiCase("routh_array", "MIMO transfer function",
            lambda: mc.routh_array(mc.error_tf_mimo()), ValueError, "SISO"),
    ApiCase("parse_number", "a symbol where a number is required",
            lambda: mc.design.parse_number("s"), ValueError, "unknown symbol"),
    ApiCase("parse_complex", "truncated text",
            lambda: mc.design.parse_complex("1+"), ValueError,
            "unexpected end of input"),
    ApiCase("poles_from_gains", "NaN gain",
            lambda: mc.design.poles_from_gains(NAN, 1, 1), ValueError,
            "finite"),
    ApiCase("gains_from_poles", "non-conjugate pair",
            lambda: mc.gains_from_poles([-1 + 1j, -1 - 2j, -3]), ValueError,
            "no complex-conjugate partner"),
    ApiCase("gains_from_poles", "right-half-plane pole",
            lambda: mc.gains_from_poles([1, -1, -2]), ValueError,
            "right half-plane"),
    ApiCase("gains_from_poles", "wrong number of poles",
            lambda: mc.gains_from_poles([-1, -2]), ValueError,
            "exactly 3 poles"),
    ApiCase("gains_from_poles", "NaN pole",
            lambda: mc.gains_from_poles([NAN, -1, -2]), ValueError,
            "not finite"),
    ApiCase("poles_from_spec", "negative damping",
            lambda: mc.poles_from_spec(zeta=-1, wn=1), ValueError,
            "zeta must be a finite positive number"),
    ApiCase("lyapunov_gains_from_poles", "two poles",
            lambda: mc.lyapunov_gains_from_poles([-1, -2]), ValueError,
            "give 3 poles"),
    ApiCase("verify_gains", "unstable (negative) gain",
            lambda: mc.verify_gains(-1, 2, 3), ValueError,
            "kd must be positive"),
    ApiCase("plot_stability_region", "unknown gain axis",
            lambda: mc.plot_stability_region(x="kq"), ValueError,
            "is not a gain"),
    # --- sweeps and reproduce -------------------------------------------------
    ApiCase("sweep", "unknown law", lambda: mc.sweep("pid"),
            ValueError, "unknown law"),
    ApiCase("sweep", "negative gain in the batch",
            lambda: mc.sweep("inverse-dynamics", gains={"kd": [1, -2]}),
            ValueError, "kd must be positive"),
    ApiCase("stability_map", "negative kd",
            lambda: mc.stability_map(kd=-1), ValueError, "kd must be positive"),
    ApiCase("reproduce", "unwritable output folder",
            lambda: mc.reproduce.reproduce(out="/proc/manipctl"), ValueError,
            "cannot write to"),
    ApiCase("make_scenario", "unknown law",
            lambda: mc.make_scenario("pid"), ValueError, "unknown law"),
    ApiCase("validate_gains", "zero gain",
            lambda: mc.validate_gains("lyapunov", {"lam": 0}), ValueError,
            "lam must be positive"),
    ApiCase("sweep", "negative payload",
            lambda: mc.sweep("lyapunov", payloads=[-1]), ValueError,
            "payload must be non-negative"),
    ApiCase("simulate_free", "initial state wrong shape",
            lambda: mc.simulate_free(initial_state=(1, 2)), ValueError,
            "4 entries"),
    ApiCase("simulate_free", "energy tolerance <= 0",
            lambda: mc.simulate_free(energy_tol=0), ValueError,
            "energy_tol must be positive"),
    # --- issue 15, class 1: bounded symbolic work ---------------------------
    ApiCase("routh_array", "degree after expansion beyond the limit (nested powers)",
            lambda: mc.routh_array("(s^10)^10 + 1"), ValueError,
            "degree after expansion"),
    ApiCase("routh_array", "more coefficients than the limit",
            lambda: mc.routh_array([1] * 70), ValueError, "at most 64"),
    ApiCase("routh_array", "more symbols than the limit",
            lambda: mc.routh_array("1 a b c d e f g"), ValueError,
            "MAX_SYMBOLS"),
    ApiCase("routh_array", "symbolic polynomial above the symbolic degree",
            lambda: mc.routh_array("1 a 1 1 1 1 1 1"), ValueError,
            "MAX_SYMBOLIC_DEGREE"),
    ApiCase("routh_array", "symbolic coefficients with too many terms",
            lambda: mc.routh_array("(s+a)(s+b)(s+c)(s+d)(s+e)"), ValueError,
            "MAX_SYMBOLIC_TERMS"),
    ApiCase("routh_array", "zero pivot at a degree beyond the epsilon method",
            lambda: mc.routh_array("s^64 + 1"), ValueError,
            "MAX_EPSILON_DEGREE"),
    ApiCase("routh_array", "exact coefficients too large for the work bound",
            lambda: mc.routh_array([1] + [1.2345678901234567e-290] * 64),
            ValueError, "MAX_EXACT_SIZE"),
    ApiCase("parse_polynomial", "digit separator in a number",
            lambda: mc.parse_polynomial("s + 1_2"), ValueError,
            "digit separators"),
    # --- issue 15, class 2: a diverged run inside an analysis -----------------
    ApiCase("exactness_check", "delta so large the nonlinear run diverges",
            lambda: mc.exactness_check(delta=(3e4, -3e4)),
            mc.linear.CheckDiverged, "diverged at t ="),
    ApiCase("harmonic_residual_check", "disturbance so large the run diverges",
            lambda: mc.harmonic_residual_check(disturbance=(3e4, -3e4)),
            mc.linear.CheckDiverged, "Routh on the linear model: stable"),
    # --- issue 15, class 4: silent coercion and raw exceptions -----------------
    ApiCase("simulate", "complex disturbance array",
            _sim(disturbance=np.array([1 + 2j, 0j])), TypeError,
            "real numbers"),
    ApiCase("mass_matrix", "complex angles", lambda: mc.mass_matrix(
        None, np.array([0.1 + 0j, 0j])), TypeError, "real numbers"),
    ApiCase("exactness_check", "complex delta",
            lambda: mc.exactness_check(delta=np.array([1j, 0])), TypeError,
            "real numbers"),
    ApiCase("error_frequency_response", "complex frequencies",
            lambda: mc.linear.error_frequency_response(omega=np.array([1j])),
            TypeError, "real numbers"),
    ApiCase("routh_array", "complex array with zero imaginary parts",
            lambda: mc.routh_array(np.array([1, 2 + 0j, 3])), ValueError,
            "is complex"),
    ApiCase("sweep", "complex gains",
            lambda: mc.sweep("inverse-dynamics", gains={"kp": np.array([1j])}),
            TypeError, "real numbers"),
    ApiCase("ArmParams", "int too large for a float",
            lambda: mc.ArmParams(m1=10 ** 400), ValueError, "must be finite"),
    ApiCase("error_tf", "int too large for a float",
            lambda: mc.error_tf(kd=10 ** 400), ValueError, "too large"),
    ApiCase("verify_gains", "int too large for a float",
            lambda: mc.verify_gains(10 ** 400, 1, 1), ValueError, "finite"),
    ApiCase("QuinticMove", "int too large for a float",
            lambda: mc.QuinticMove(duration=10 ** 400), ValueError, "too large"),
    ApiCase("sweep", "gain int too large for a float",
            lambda: mc.sweep("inverse-dynamics", gains={"kp": [10 ** 400]}),
            ValueError, "too large"),
    ApiCase("stability_map", "kd int too large for a float",
            lambda: mc.stability_map(kd=10 ** 400), ValueError, "too large"),
    # --- issue 15, class 5: memory and time bounds over all the work ----------
    ApiCase("stability_map", "grid whose allocation exceeds the memory bound",
            lambda: mc.stability_map(n=(180, 180), progress=False), ValueError,
            "GiB of trajectories and buffers"),
    ApiCase("stability_map", "absurd grid", lambda: mc.stability_map(
        n=(10 ** 6, 10 ** 6)), ValueError, "at most 1e7"),
    ApiCase("sweep", "sweep work bound exceeded",
            lambda: mc.sweep("inverse-dynamics", gains={"kp": [21.0] * 4},
                             t_final=1.0, progress=False, chunk_size=1,
                             max_total_rhs_evals=10),
            mc.SimulationError, "max_total_rhs_evals"),
    ApiCase("sweep", "work bound not a positive integer",
            lambda: mc.sweep("inverse-dynamics", max_total_rhs_evals=0),
            ValueError, "max_total_rhs_evals must be a positive integer"),
    # --- issue 22: grids of `manipctl sweep` (checked before any run) -------
    ApiCase("simulate", "rtol of 1 or more (class 6)",
            _sim(rtol=5.0), ValueError, "rtol must be below 1"),
    ApiCase("grid", "rtol of 1 or more, as simulate (class 6)",
            lambda: __import__("manipctl.grid.plan", fromlist=["_"]).make_plan(
                __import__("manipctl.grid.config", fromlist=["_"]).parse_config(
                    {"law": "inverse-dynamics", "engine": "block",
                     "fixed": {"rtol": 5.0}, "grid": {"kp": [1.0]}})),
            ValueError, "rtol must be below 1"),
    ApiCase("grid", "output grid of 1e10 points a member (class 5)",
            lambda: __import__("manipctl.grid.config", fromlist=["_"])
            .parse_config({"law": "inverse-dynamics",
                           "fixed": {"output_rate": 1e6, "t_final": 1e4},
                           "grid": {"kp": [1.0]}}),
            ValueError, "points a member: at most 2,000,000"),
    ApiCase("grid", "more members than the limit (class 4)",
            lambda: __import__("manipctl.grid.config", fromlist=["_"])
            .parse_config({"law": "inverse-dynamics",
                           "grid": {"kp": [float(k) for k in range(1, 1002)],
                                    "ki": [float(k) for k in range(1, 1002)]}}),
            ValueError, "members: at most 1,000,000"),
    ApiCase("grid", "a value of 8 MB, quoted short (class 5)",
            lambda: __import__("manipctl.grid.config", fromlist=["_"])
            .parse_config({"law": "inverse-dynamics",
                           "grid": {"kp": ["a" * 8_000_000]}}),
            TypeError, "must be a number, got 'aaaaaaaaaaaaaaaaa...aaaaaaaaaaaaaaaaaa'"),
    # --- issues 21 and 22: one validator, result files, the law's errors -------
    ApiCase("QuinticMove", "duration beyond any horizon",
            lambda: mc.QuinticMove(duration=1e300), ValueError, "too large"),
    ApiCase("simulate", "a law whose code raises (the law's error)",
            lambda: mc.simulate(_raising_law(), t_final=0.05), ValueError,
            "law 'raises-at-once' raised ZeroDivisionError"),
    ApiCase("load_result", "missing file",
            lambda: mc.load_result(_scratch("missing.npz")), ValueError,
            "no such file"),
    ApiCase("load_result", "truncated file",
            lambda: mc.load_result(_damaged(lambda b: b[:len(b) // 2])),
            ValueError, "is not a saved manipctl result"),
    ApiCase("load_result", "a byte of the data changed",
            lambda: mc.load_result(_damaged(
                lambda b: b[:200] + bytes([b[200] ^ 1]) + b[201:])),
            ValueError, "is not a saved manipctl result"),
    # --- issue 22, class 3: the law contract, the same on every engine --------
    *[ApiCase("simulate", f"law returns one torque entry on 2 joints ({e})",
              _sim(controller=_contract_law("short"), engine=e), ValueError,
              "returned shape (1,), expected shape (2,)") for e in
      ("block", "fast")],
    *[ApiCase("simulate", f"law writes into its argument qd ({e})",
              _sim(controller=_contract_law("writes"), engine=e), ValueError,
              "writes into one of its arguments") for e in ("block", "fast")],
    # --- issue 26: margins ---------------------------------------------------
    ApiCase("margins", "a law without a linear model",
            lambda: mc.margins("pd-gravity"), ValueError, "no linear error model"),
    ApiCase("margins", "a frequency grid of one point",
            lambda: mc.margins("inverse-dynamics", omega=[1.0]), ValueError,
            "at least 2 positive finite frequencies"),
    # --- issue 26: tune ------------------------------------------------------
    ApiCase("tune", "empty bounds", lambda: mc.tune("inverse-dynamics", {}),
            ValueError, "bounds are empty"),
    ApiCase("tune", "lower bound above the upper",
            lambda: mc.tune("inverse-dynamics", {"kp": [50.0, 10.0]}),
            ValueError, "need low < high"),
    ApiCase("tune", "an unknown gain",
            lambda: mc.tune("inverse-dynamics", {"kq": [1.0, 2.0]}),
            ValueError, "unknown gain 'kq'"),
    ApiCase("tune", "an unknown objective",
            lambda: mc.tune("inverse-dynamics", {"kp": [1.0, 2.0]},
                            objective="overshoot"),
            ValueError, "unknown objective 'overshoot'"),
    ApiCase("tune", "a zero budget",
            lambda: mc.tune("inverse-dynamics", {"kp": [1.0, 2.0]},
                            max_evaluations=0),
            ValueError, "max_evaluations must be from 1"),
    ApiCase("tune", "a log search with a bound at 0",
            lambda: mc.tune("inverse-dynamics", {"kp": [0.0, 2.0]}),
            ValueError, "needs low > 0"),
    ApiCase("tune", "an unknown scenario key",
            lambda: mc.tune("inverse-dynamics", {"kp": [1.0, 2.0]},
                            scenarios=[{"mass": 1.0}]),
            ValueError, "unknown scenario key 'mass'"),
    ApiCase("tune", "an unknown Dask scheduler",
            lambda: mc.tune("inverse-dynamics", {"kp": [1.0, 2.0]}, scheduler="thread"),
            ValueError, "scheduler must be one of synchronous, threads, processes"),
    ApiCase("tune", "workers without a local Dask cluster",
            lambda: mc.tune("inverse-dynamics", {"kp": [1.0, 2.0]}, n_workers=2),
            ValueError, "n_workers sizes a local Dask cluster"),
    ApiCase("tune", "a settling band of zero",
            lambda: mc.tune("inverse-dynamics", {"kp": [1.0, 2.0]}, band=0.0),
            ValueError, "band must be a positive number"),
    ApiCase("margin_map", "times and configurations both",
            lambda: mc.margin_map("inverse-dynamics", times=[0.0],
                                  configurations=[[0.0, 0.0]]),
            ValueError, "not both"),
    ApiCase("margin_map", "a negative payload",
            lambda: mc.margin_map("inverse-dynamics", payloads=[-1.0]),
            ValueError, "payloads must be finite masses >= 0"),
    ApiCase("margin_map", "a law that cannot hold the arm there",
            lambda: mc.margin_map("pd-gravity", configurations=[[0.0, 0.5]],
                                  payloads=[1.0]),
            ValueError, "cannot hold the arm on the reference"),
    # a folder or a missing folder as an output file: refused before any
    # temporary file exists (before, a folder `out` saved `out.npz` beside
    # it, outside the folder named, and the errors named the temporary file)
    ApiCase("SimulationResult.save", "a folder as the file name",
            lambda: mc.simulate(t_final=0.02).save(
                os.path.dirname(_scratch("x"))),
            ValueError, "must name a file, got the folder"),
    ApiCase("load_result", "a folder as the file name",
            lambda: mc.load_result(os.path.dirname(_scratch("x"))),
            ValueError, "must name a file, got the folder"),
    ApiCase("SimulationResult.save", "a file in a missing folder",
            lambda: mc.simulate(t_final=0.02).save(_scratch("no/run.npz")),
            ValueError, "does not exist; create it first"),
    ApiCase("SimulationResult.to_csv", "a folder as the file name",
            lambda: mc.simulate(t_final=0.02).to_csv(
                os.path.dirname(_scratch("x"))),
            ValueError, "it is a folder; give a file name"),
    ApiCase("error_tf_mimo", "a million joints (unbounded memory before)",
            lambda: mc.error_tf_mimo(n=10**6), ValueError,
            "n must be an integer from 1 to 64"),
    ApiCase("error_ss", "a million joints (unbounded memory before)",
            lambda: mc.error_ss(n=10**6), ValueError,
            "n must be an integer from 1 to 64"),
    ApiCase("final_value", "negative tolerance (an integrator was 'valid')",
            lambda: mc.final_value(__import__("control").tf([1], [1, 0]),
                                   tol=-1.0), ValueError,
            "tol must be non-negative"),
    ApiCase("final_value", "NaN tolerance (an integrator was 'valid')",
            lambda: mc.final_value(__import__("control").tf([1], [1, 0]),
                                   tol=NAN), ValueError, "tol must be finite"),
    ApiCase("predict_residual", "FFT samples beyond the work bound",
            lambda: mc.predict_residual(n_samples=10**9), ValueError,
            "n_samples must be an integer from 8 to 65,536"),
    ApiCase("predict_residual", "iterations beyond the work bound",
            lambda: mc.predict_residual(iterations=10**9), ValueError,
            "iterations must be an integer from 0 to 100"),
    ApiCase("simulate", "t_eval a 2-D table (it was flattened)",
            _sim(t_eval=[[0.0, 0.01], [0.02, 0.03]]), ValueError,
            "t_eval must be a 1-D array of times, got shape (2, 2)"),
    ApiCase("simulate", "unknown solver method (block)",
            _sim(method="rk45"), ValueError,
            "unknown method 'rk45'; choose one of RK45"),
    ApiCase("simulate", "unknown solver method (fast: it was ignored)",
            _sim(method="bogus", engine="fast"), ValueError,
            "unknown method 'bogus'; choose one of RK45"),
    # a run index of a sweep, checked (numpy's own IndexError messages, and
    # an ambiguous-truth ValueError for True, before)
    ApiCase("SweepResult.result", "run index out of range",
            lambda: _two_runs().result(2), ValueError,
            "run index 2 is out of range: the sweep has 2 runs"),
    ApiCase("SweepResult.result", "run index True",
            lambda: _two_runs().result(True), TypeError,
            "a run index must be an integer, got True"),
    ApiCase("SweepResult.scenario", "run index 1.0",
            lambda: _two_runs().scenario(1.0), TypeError,
            "a run index must be an integer, got 1.0"),
]


def _two_runs():
    """A sweep of two short runs (the compiled sweep kernel)."""
    return mc.sweep("inverse-dynamics", {"kp": [21.0, 30.0]}, t_final=0.02,
                    progress=False)


def _scratch(name):
    """A path in a fresh temporary folder."""
    import os
    import tempfile
    return os.path.join(tempfile.mkdtemp(prefix="manipctl-bad-"), name)


def _damaged(change):
    """A saved result whose bytes `change` damaged; its path."""
    path = mc.simulate(t_final=0.02).save(_scratch("run.npz"))
    with open(path, "rb") as fh:
        raw = fh.read()
    with open(path, "wb") as fh:
        fh.write(change(raw))
    return path


def _raising_law():
    @mc.control_law(name="raises-at-once", gains={"kp": 1.0})
    def law(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return (k.kp / 0.0) * (qd - q)   # a Python float: ZeroDivisionError
    return law


CLI_CASES = [
    CliCase("manipctl", "no command", (), "required"),
    CliCase("manipctl", "unknown command", ("fly",), "invalid choice"),
    CliCase("manipctl simulate", "unknown law",
            ("simulate", "--law", "pid"), "invalid choice"),
    CliCase("manipctl simulate", "gain not a number",
            ("simulate", "--gains", "kd=abc"), "must be a number"),
    CliCase("manipctl simulate", "unknown gain name",
            ("simulate", "--gains", "kp=1", "--law", "lyapunov"),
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
    CliCase("manipctl simulate", "huge disturbance",
            ("simulate", "--disturbance", "1e300", "0"), "too large"),
    CliCase("manipctl simulate", "huge finite gain",
            ("simulate", "--gains", "kp=1e300"), "too large"),
    CliCase("manipctl simulate", "sample time far too short",
            ("simulate", "--law", "discontinuous", "--sample-time",
             "1e-310"), "too short"),
    CliCase("manipctl simulate", "t_final = 0", ("simulate", "--t-final", "0"),
            "t_final must be positive"),
    CliCase("manipctl simulate", "t_final < 0", ("simulate", "--t-final", "-1"),
            "t_final must be positive"),
    CliCase("manipctl simulate", "one disturbance value",
            ("simulate", "--disturbance", "1"), "takes 2 numbers"),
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
            ("compare", "--law", "discontinuous"), "invalid choice"),
    CliCase("manipctl compare", "one disturbance value",
            ("compare", "--disturbance", "1"), "expected 2 arguments"),
    CliCase("manipctl compare", "unknown gain name",
            ("compare", "--gains", "kx=1"), "unknown gain"),
    CliCase("manipctl routh", "no polynomial", ("routh",), "required"),
    CliCase("manipctl routh", "unbalanced parentheses",
            ("routh", "s^3+(2"), "unbalanced parentheses"),
    CliCase("manipctl routh", "code instead of a polynomial",
            ("routh", "__import__('os').system('id')"), "may not contain '__'"),
    CliCase("manipctl routh", "NaN coefficient", ("routh", "1", "nan", "2"),
            "not a finite number"),
    CliCase("manipctl routh", "zero polynomial", ("routh", "0", "0"),
            "zero polynomial"),
    CliCase("manipctl routh", "empty text", ("routh", ""), "empty"),
    CliCase("manipctl place", "two poles", ("place", "--poles", "-1", "-2"),
            "exactly 3 poles"),
    CliCase("manipctl place", "non-conjugate pair",
            ("place", "--poles", "-1+1j", "-1-2j", "-3"),
            "no complex-conjugate partner"),
    CliCase("manipctl place", "right-half-plane pole",
            ("place", "--poles", "1", "-1", "-2"), "right half-plane"),
    CliCase("manipctl place", "not numbers", ("place", "--poles", "a", "b", "c"),
            "unknown symbol"),
    CliCase("manipctl routh", "two numbers in a row (a typo)",
            ("routh", "s^3 + 12 s^2 + 21 s + 1 0"), "two numbers in a row"),
    CliCase("manipctl place", "poles so large the gains overflow",
            ("place", "--poles", "-1e200", "-1e200", "-1e200"),
            "not finite"),
    CliCase("manipctl reproduce", "unwritable folder",
            ("reproduce", "--out", "/proc/manipctl"), "cannot write to"),
    CliCase("manipctl reproduce", "zero jobs", ("reproduce", "--jobs", "0"),
            "--jobs must be an integer from 1 to 256"),
    CliCase("manipctl reproduce", "jobs not a number",
            ("reproduce", "--jobs", "x"), "--jobs must be an integer from 1 to 256"),
    CliCase("manipctl compare", "negative gain",
            ("compare", "--gains", "kd=-2"), "must be positive"),
    # --- issue 15 ------------------------------------------------------------
    CliCase("manipctl routh", "largest exponent with a zero pivot (class 1)",
            ("routh", "s^64 + 1"), "MAX_EPSILON_DEGREE"),
    CliCase("manipctl routh", "nested powers past the degree limit (class 1)",
            ("routh", "(s^10)^10 + 1"), "degree after expansion"),
    CliCase("manipctl routh", "eight symbolic coefficients (class 1)",
            ("routh", "1 a b c d e f g h"), "MAX_SYMBOLS"),
    CliCase("manipctl routh", "thousands of arguments (class 1)",
            ("routh",) + ("1",) * 3000, "at most 65"),
    CliCase("manipctl compare", "plot path empty (class 3)",
            ("compare", "--plot", ""), "empty path"),
    CliCase("manipctl compare", "plot path '-' (class 3)",
            ("compare", "--plot", "-"), "standard output"),
    CliCase("manipctl compare", "plot path a directory (class 3)",
            ("compare", "--plot", "/tmp"), "is a directory"),
    CliCase("manipctl simulate", "CSV path empty (class 3)",
            ("simulate", "--csv", ""), "empty path"),
    CliCase("manipctl simulate", "CSV path '-' (class 3)",
            ("simulate", "--csv", "-"), "standard output"),
    CliCase("manipctl simulate", "CSV path a directory (class 3)",
            ("simulate", "--csv", "."), "is a directory"),
    CliCase("manipctl simulate", "plot path a directory (class 3)",
            ("simulate", "--plot", "/tmp/"), "is a directory"),
    CliCase("manipctl simulate", "plot path empty (class 3)",
            ("simulate", "--plot", ""), "empty path"),
    CliCase("manipctl simulate", "same path for --csv and --plot (class 3)",
            ("simulate", "--csv", "run.png", "--plot", "run.png"),
            "name the same file"),
    CliCase("manipctl simulate", "law on an arm it does not support",
            ("simulate", "--law", "slotine-li-adaptive", "--links", "3"),
            "supports 2-joint planar arms only"),
    CliCase("manipctl simulate", "--save onto the --csv file (class 3)",
            ("simulate", "--csv", "run.npz", "--save", "run"),
            "name the same file"),
    CliCase("manipctl simulate", "--save a directory (class 3)",
            ("simulate", "--save", "."), "is a directory"),
    CliCase("manipctl region", "--out a directory (class 3)",
            ("region", "--out", "."), "is a directory"),
    CliCase("manipctl reproduce", "empty output folder (class 3)",
            ("reproduce", "--out", ""), "must not be empty"),
    CliCase("manipctl reproduce", "output folder is a file (class 3)",
            ("reproduce", "--out", "/etc/hostname"), "not a folder"),
    CliCase("manipctl reproduce", "jobs = 2**31 - 1 (class 4)",
            ("reproduce", "--jobs", "2147483647"),
            "--jobs must be an integer from 1 to 256"),
    CliCase("manipctl reproduce", "jobs with 400 digits (class 4)",
            ("reproduce", "--jobs", "9" * 400),
            "--jobs must be an integer from 1 to 256"),
    CliCase("manipctl reproduce", "jobs as a float (class 4)",
            ("reproduce", "--jobs", "2.0"),
            "--jobs must be an integer from 1 to 256"),
    CliCase("manipctl reproduce", "links = 2**63 (class 4)",
            ("reproduce", "--links", str(2 ** 63)), "--links must be an integer"),
    CliCase("manipctl simulate", "arm link index with 5000 digits (class 4)",
            ("simulate", "--arm", "m" + "1" * 5000 + "=1"), "this arm has links"),
    CliCase("manipctl region", "huge --points (class 4)",
            ("region", "--points", "2147483647"), "--points must be an integer"),
    CliCase("manipctl compare", "-inf read as a value, not an option (class 6)",
            ("compare", "--disturbance", "-inf", "0"), "must be finite"),
    CliCase("manipctl errortf", "digit separator (class 6)",
            ("errortf", "--kd", "1_2"), "digit separators"),
    CliCase("manipctl errortf", "non-ASCII digits (class 6)",
            ("errortf", "--kd", "\u0661\u0662"), "ASCII digits"),
    CliCase("manipctl compare", "digit separator in a gain (class 6)",
            ("compare", "--gains", "kd=1_2"), "digit separators"),
    CliCase("manipctl place", "digit separator in --t-final (class 6)",
            ("place", "--poles", "-1", "-2", "-3", "--t-final", "1_0"),
            "digit separators"),
    CliCase("manipctl routh", "digit separator in a coefficient (class 6)",
            ("routh", "1", "1_2"), "digit separators"),
    # --- manipctl arms (issue 24) ------------------------------------------
    CliCase("manipctl arms", "unexpected argument", ("arms", "puma560"),
            "unrecognized arguments: puma560"),
    # --- manipctl compare --arm (issue 24) ---------------------------------
    CliCase("manipctl compare", "--arm with a law without the per-joint model",
            ("compare", "--arm", "puma560", "--law", "lyapunov"),
            "no per-joint linear check"),
    CliCase("manipctl compare", "--arm with a law without a linear model",
            ("compare", "--arm", "puma560", "--law", "pd-gravity"),
            "no linear error model"),
    CliCase("manipctl compare", "--arm with a 2-link-only option",
            ("compare", "--arm", "puma560", "--sample-time", "0.01"),
            "check of the 2-link arm"),
    CliCase("manipctl compare", "--arm with the wrong count of --delta",
            ("compare", "--arm", "puma560", "--delta", "0.2", "-0.1"),
            "--delta takes 6 numbers"),
    CliCase("manipctl compare", "--arm with a negative payload",
            ("compare", "--arm", "puma560", "--payload", "-1"),
            "must be non-negative"),
    CliCase("manipctl compare", "--model-link-mass without KG",
            ("compare", "--arm", "puma560", "--model-link-mass", "2"),
            "takes LINK=KG"),
    CliCase("manipctl compare", "--model-link-mass of an unknown link",
            ("compare", "--arm", "puma560", "--model-link-mass", "elbow=1"),
            "unknown link 'elbow'"),
    CliCase("manipctl compare", "--model-link-mass on a planar arm",
            ("compare", "--arm", "planar:3", "--model-link-mass", "2=1"),
            "no per-link mass"),
    CliCase("manipctl compare", "--payload without --arm",
            ("compare", "--payload", "1"), "--payload needs --arm"),
    CliCase("manipctl compare", "--arm unknown robot",
            ("compare", "--arm", "robbie"), "--arm"),
    # --- manipctl course (issue 27) -----------------------------------------
    CliCase("manipctl course editions", "unknown lesson",
            ("course", "editions", "out", "--only", "99"), "no lesson '99'"),
    CliCase("manipctl course grade", "no such folder",
            ("course", "grade", "no-such-submissions", "--out", "s.csv"),
            "no such folder"),
    # --- issue 22: `manipctl sweep` ---------------------------------------
    CliCase("manipctl sweep", "--connect-timeout without --scheduler",
            ("sweep", "--config", "g.toml", "--out", "o.nc",
             "--connect-timeout", "5"), "not without it"),
    CliCase("manipctl sweep", "--connect-timeout of 0 (class 4)",
            ("sweep", "--config", "g.toml", "--out", "o.nc", "--scheduler",
             "tcp://127.0.0.1:9", "--connect-timeout", "0"),
            "--connect-timeout must be in (0, 86400]"),
    CliCase("manipctl sweep", "missing grid file",
            ("sweep", "--config", "no-such-grid.toml", "--out", "o.nc"),
            "no-such-grid.toml"),
    # --- issues 21 and 22: every option through the API's validator ----------
    CliCase("manipctl simulate", "sample time 0 for a sampled law",
            ("simulate", "--law", "discontinuous", "--sample-time", "0"),
            "sample_time must be positive"),
    CliCase("manipctl simulate", "sample time longer than the run",
            ("simulate", "--law", "inverse-dynamics", "--sample-time",
             "2", "--t-final", "1"), "is longer than the run"),
    CliCase("manipctl simulate", "delay without a sample time",
            ("simulate", "--delay", "--t-final", "0.05"),
            "delay=True needs a sampled controller"),
    CliCase("manipctl simulate", "negative torque limit",
            ("simulate", "--torque-limit", "-3", "--t-final", "0.05"),
            "torque_limit must be positive and finite"),
    CliCase("manipctl simulate", "torque limits of the wrong count",
            ("simulate", "--torque-limit", "1", "2", "3", "--t-final", "0.05"),
            "one number or 2"),
    CliCase("manipctl simulate", "negative rate limit",
            ("simulate", "--rate-limit", "-5", "--t-final", "0.05"),
            "rate_limit must be positive and finite"),
    CliCase("manipctl simulate", "NaN torque lag",
            ("simulate", "--torque-lag", "nan", "--t-final", "0.05"),
            "--torque-lag"),
    CliCase("manipctl simulate", "negative torque lag",
            ("simulate", "--torque-lag", "-0.01", "--t-final", "0.05"),
            "torque_lag must be positive and finite"),
    CliCase("manipctl simulate", "unknown friction key",
            ("simulate", "--friction", "visc=1", "--t-final", "0.05"),
            "--friction takes k=v pairs"),
    CliCase("manipctl simulate", "negative Coulomb friction",
            ("simulate", "--friction", "coulomb=-1", "--t-final", "0.05"),
            "non-negative"),
    CliCase("manipctl simulate", "anti-windup without a torque limit",
            ("simulate", "--anti-windup", "--t-final", "0.05"),
            "anti_windup needs a torque limit"),
    CliCase("manipctl simulate", "unknown anti-windup method",
            ("simulate", "--anti-windup", "clamp", "--torque-limit", "5",
             "--t-final", "0.05"), "--anti-windup takes"),
    CliCase("manipctl simulate", "zero counts per revolution",
            ("simulate", "--quantization", "0", "--sample-time", "0.01",
             "--t-final", "0.05"), "--quantization must be an integer"),
    CliCase("manipctl simulate", "NaN noise",
            ("simulate", "--noise", "nan", "--sample-time", "0.01",
             "--t-final", "0.05"), "--noise must be finite"),
    CliCase("manipctl simulate", "negative noise std",
            ("simulate", "--noise", "-1e-3", "--sample-time", "0.01",
             "--t-final", "0.05"), "non-negative"),
    CliCase("manipctl simulate", "noise without a sample time",
            ("simulate", "--noise", "1e-3", "--t-final", "0.05"),
            "give a sample_time"),
    CliCase("manipctl simulate", "bad velocity spelling",
            ("simulate", "--velocity", "estimated:soon", "--sample-time",
             "0.01", "--t-final", "0.05"), "velocity takes measured, estimated"),
    CliCase("manipctl simulate", "negative velocity filter",
            ("simulate", "--velocity", "estimated:-1", "--sample-time", "0.01",
             "--t-final", "0.05"), "velocity_filter (s) must be non-negative"),
    CliCase("manipctl compare", "--delay without --sample-time",
            ("compare", "--delay"), "--delay needs --sample-time"),
    CliCase("manipctl compare", "sampling check of a law without the model",
            ("compare", "--law", "lyapunov", "--sample-time", "0.1"),
            "no discrete-time error model"),
    CliCase("manipctl simulate", "rtol of 1 or more",
            ("simulate", "--rtol", "5"), "rtol must be below 1"),
    CliCase("manipctl simulate", "more output rows than the bound",
            ("simulate", "--t-final", "1e5", "--output-rate", "100"),
            "points: at most"),
    CliCase("manipctl region", "--t-final without simulated points",
            ("region", "--t-final", "5"), "has no effect"),
    CliCase("manipctl reproduce", "huge disturbance (refused before any run)",
            ("reproduce", "--disturbance", "1e300", "0"), "too large"),
    CliCase("manipctl reproduce", "payload beyond the limit",
            ("reproduce", "--payload", "1e9"), "too large"),
    # --- issue 26: `manipctl margins` -----------------------------------------
    CliCase("manipctl margins", "a law without a linear model",
            ("margins", "--law", "pd-gravity"), "no linear error model"),
    CliCase("manipctl margins", "an unknown gain",
            ("margins", "--gains", "kq=1"), "unknown gain 'kq'"),
    CliCase("manipctl margins", "--times without --map",
            ("margins", "--times", "0,1"), "--times is an option of --map"),
    # --- issue 26: `manipctl tune` (files in tests/data) ------------------------
    CliCase("manipctl tune", "empty bounds",
            ("tune", "--config", _TUNE_DATA + "tune_empty_bounds.toml"),
            "bounds are empty"),
    CliCase("manipctl tune", "lower bound above the upper",
            ("tune", "--config", _TUNE_DATA + "tune_inverted_bounds.toml"),
            "need low < high"),
    CliCase("manipctl tune", "an unknown objective",
            ("tune", "--config", _TUNE_DATA + "tune_unknown_objective.toml"),
            "unknown objective 'overshoot'"),
    CliCase("manipctl tune", "an unknown gain",
            ("tune", "--config", _TUNE_DATA + "tune_unknown_gain.toml"),
            "unknown gain 'kq'"),
    CliCase("manipctl tune", "a zero budget",
            ("tune", "--config", _TUNE_DATA + "tune_zero_budget.toml"),
            "maxiter must be from 1"),
    CliCase("manipctl tune", "a grid over no key",
            ("tune", "--config", _TUNE_DATA + "tune_empty_grid.toml"),
            "the grid is empty"),
    CliCase("manipctl tune", "a gain in the grid",
            ("tune", "--config", _TUNE_DATA + "tune_gain_in_grid.toml"),
            "not gains"),
    CliCase("manipctl tune", "--out not a TOML file",
            ("tune", "--config", _TUNE_DATA + "tune_zero_budget.toml",
             "--out", "tuned.txt"), "extension must be one of .toml"),
    CliCase("manipctl tune", "an unknown --scheduler",
            ("tune", "--config", _TUNE_DATA + "tune_zero_budget.toml",
             "--scheduler", "thread"), "scheduler must be one of"),
    CliCase("manipctl tune", "--workers without a local --scheduler",
            ("tune", "--config", _TUNE_DATA + "tune_zero_budget.toml",
             "--workers", "2"), "--workers sizes a local cluster"),
    # one TOML schema, --arm NAME (issues 23, 24)
    CliCase("manipctl simulate", "unknown key in a config (schema)",
            ("simulate", "--config", _TUNE_DATA + "config_unknown_key.toml"),
            "allowed: gains, links, arm"),
    CliCase("manipctl simulate", "a [grid] in a simulate config",
            ("simulate", "--config", _TUNE_DATA + "config_with_grid.toml"),
            "allowed: law, engine, fixed, output"),
    CliCase("manipctl simulate", "unknown arm name",
            ("simulate", "--arm", "puma600"), "unknown arm 'puma600'"),
    CliCase("manipctl simulate", "--links against a named arm",
            ("simulate", "--arm", "planar:3", "--links", "2"), "has 3 joints"),
    CliCase("manipctl reproduce", "a spatial arm with a 2-joint disturbance",
            ("reproduce", "--arm", "puma560", "--disturbance", "1", "0.5"),
            "--disturbance takes 6 numbers"),
    CliCase("manipctl reproduce", "planar parameters as --arm",
            ("reproduce", "--arm", "m2=1.5"), "takes a robot name"),
    CliCase("manipctl sweep", "planar parameters as --arm",
            ("sweep", "--config", _TUNE_DATA + "config_unknown_key.toml",
             "--out", "o.nc", "--arm", "m2=1"), "takes an arm name"),
    # --- a new user's slips (session 10) -----------------------------------
    CliCase("manipctl simulate", "gains separated by a space, not a comma",
            ("simulate", "--gains", "kd=12", "kp=21"),
            "separated by commas: --gains kd=12,kp=21"),
    CliCase("manipctl laws", "a mistyped option",
            ("laws", "--jsn"), "unrecognized arguments: --jsn (see "
            "'manipctl COMMAND --help'"),
]


def _classes_and_limits():
    """The reliability classes of issue 15 and the limits, read from the code."""
    from manipctl import _validate
    from manipctl.cli.args import INT_LIMIT
    from manipctl.design import polyparse as pp, routh as rt
    from manipctl.sim import batch
    gib = batch.MAX_SWEEP_BYTES / 2 ** 30
    return [
        "",
        "## Classes of bad input and the limits",
        "",
        "Each class is checked at its root, by rows of the tables on this page "
        "and by a property-based test that generates members of the class "
        "(`tests/test_reliability.py`, each case under a pytest-timeout bound).",
        "",
        "1. **Bounded symbolic work** (`routh`, `routh_array`, "
        "`parse_polynomial`): every accepted polynomial answers in seconds; "
        "anything beyond a limit is refused in one line naming it.",
        "",
        "   | limit | value |",
        "   |---|---|",
        f"   | degree after expansion (`polyparse.MAX_DEGREE`, nested powers count) | {pp.MAX_DEGREE} |",
        f"   | coefficients / separate arguments (`polyparse.MAX_COEFFICIENTS`) | {pp.MAX_COEFFICIENTS} |",
        f"   | symbols besides `s` (`polyparse.MAX_SYMBOLS`) | {pp.MAX_SYMBOLS} |",
        f"   | input length in characters (`polyparse.MAX_LENGTH`) | {pp.MAX_LENGTH} |",
        f"   | degree of a symbolic polynomial (`routh.MAX_SYMBOLIC_DEGREE`) | {rt.MAX_SYMBOLIC_DEGREE} |",
        f"   | monomials over all symbolic coefficients (`routh.MAX_SYMBOLIC_TERMS`) | {rt.MAX_SYMBOLIC_TERMS} |",
        f"   | degree with a zero first-column entry, epsilon method (`routh.MAX_EPSILON_DEGREE`) | {rt.MAX_EPSILON_DEGREE} |",
        f"   | degree x bits of exact numeric coefficients (`routh.MAX_EXACT_SIZE`) | {rt.MAX_EXACT_SIZE:,} |",
        f"   | operation-count backstop per array (`routh.MAX_WORK_OPS`) | {rt.MAX_WORK_OPS} |",
        "",
        "2. **A diverged run inside an analysis** is a result, not a usage "
        "error: the check raises `manipctl.linear.CheckDiverged` (time of the "
        "divergence, exact Routh verdict); `manipctl compare` and `manipctl "
        "reproduce` report it (reproduce: the diverged table runs with their "
        "times, the `t_diverged` column, the diverged checks with their Routh "
        "verdicts), run and write everything else and exit with status 1.",
        "3. **Writes**: every output file (figures, GIFs, CSV, JSON, Markdown "
        "of `reproduce`; `--csv`, `--plot`, `--save` of `simulate`; `compare "
        "--plot`; `region --out`) is written atomically through "
        "`manipctl._io` (a temporary file in the same folder, then "
        "`os.replace`), so an interruption leaves the old file or none, never "
        "a truncated one.  A symlink *at* an output file is replaced by the "
        "file (the file it pointed to is never opened); a folder that leads "
        "out of the output folder through a symlink (`out/figures -> "
        "/elsewhere`) is refused before any work.  `reproduce` checks its "
        "folder (and that no output file is a folder) before creating "
        "anything and creates it only when it writes the first file, so a "
        "refusal leaves no empty folders.  Output paths that are empty, `-`, "
        "a directory, of the wrong extension, in a missing folder, or the "
        "same file for two options (`--csv`, `--plot`, `--save`) are refused "
        "before the simulation runs, naming the path.",
        "4. **No silent coercion**: complex arrays (even with zero imaginary "
        "parts) are refused, never made real; integers too large for a float "
        "are a `ValueError`, never an `OverflowError`; JSON output never holds "
        "`Infinity` or `NaN`; every integer option of the command line "
        "(`--jobs` at most 256, `--links`, `--points`, `--grid`) is read by "
        "the one integer parser with a bounded range and a one-line error.",
        f"5. **Memory and work bounds over all the work**: a sweep (and a "
        f"stability map) may allocate at most {gib:g} GiB, counting kept "
        f"trajectories, chunk buffers, per-run records and the map's own "
        f"arrays; a sweep's default work bound is "
        f"{batch.DEFAULT_SWEEP_RHS_EVALS:.0e} right-hand-side evaluations "
        "summed over its runs (`max_total_rhs_evals`).",
        "6. **One number grammar, messages that name the cause**: every "
        "command reads numbers the same way (ASCII digits, optional sign, "
        "fraction and exponent; no `1_2`, no non-ASCII digits, no `inf`/`nan`); "
        "a value such as `-inf` or `-1e-3` is never read as an option; "
        f"integer options are bounded (at most {INT_LIMIT:,} unless the option "
        "says less); a divergence message names only causes that are present "
        f"(an initial state within {_validate.NEAR_BOUND:g} of the state "
        "bound, model mismatch, the disturbance).",
    ]


#: The classes of issue 22 ("results you can trust") and what the user gets
#: in each: ``(class, what the user gets)``, rendered on the docs page.
TRUST_CLASSES = [
    ("Stale or mixed results",
     "A result's key is everything it depends on "
     "(`manipctl.laws.fingerprint.law_fingerprint`: the law's code and the "
     "user modules it imports, the values of the globals it reads, "
     "`helper.FACTOR` included, the versions of Python, numpy, scipy, "
     "numba, python-control and this package).  The fast engine's disk "
     "cache keys its compiled modules with it, so a changed value compiles "
     "anew; a law whose torque reads a value that is not a constant (a "
     "list, an object) is compiled in memory, and the line announcing the "
     "compile says why.  "
     "`manipctl sweep` resumes only members of the same fingerprint: "
     "finished members computed before a change are computed again, with "
     "a warning naming the change (`helper.py changed`); a worker that "
     "finds the law changed during the run refuses it (`LawChanged`, a "
     "`ValueError`; exit status 2).  A damaged or forged part file is set "
     "aside and its members recomputed, with a warning naming the file.  "
     "A result's and a Dataset's provenance names the law's fingerprint."),
    ("Code from folders others can write",
     "The fast engine's cache folder is used only when this user owns it "
     "and nobody else may write it or a folder above it; otherwise a "
     "one-line warning says why and the law is compiled in memory (the run "
     "goes on, exit status 0).  A cached file is never executed, and a "
     "tampered one is rewritten; numba's files others may write are removed "
     "before numba reads them.  A symlinked `OUT.parts` folder is refused "
     "(exit status 2).  A config naming `law = \"x.py:NAME\"` runs that "
     "file: a config is as trusted as a script."),
    ("The law contract on every engine",
     "Both engines hold a law to one contract: a torque and a rate of the "
     "arm's shape (one number per joint, per state) and read-only "
     "arguments.  A law breaking it is refused with a `ValueError` naming "
     "the law and what was wrong (a write names the law and the time; exit "
     "status 2 on the command line), on the block engine as on the fast "
     "one, whose probe runs the law once in plain Python first; an index "
     "out of range is an error there too (the custom-law guide says what "
     "compiled code does not check)."),
    ("Hangs and interrupts",
     "`max_wall_time` and `max_rhs_evals` bound every run (a "
     "`SimulationError`, exit status 1); Ctrl-C stops any command with "
     "`manipctl: interrupted` and exit status 130; a scheduler that never "
     "answers is given up after `--connect-timeout` (one line, exit status "
     "2); a large grid shows progress while it is checked, and more members "
     "than the limit are refused up front."),
    ("Memory before bounds",
     "Sizes are checked before anything is allocated: an output grid too "
     "large, a sweep above its memory bound, a result file claiming more "
     "bytes than it holds are refused in one line (`ValueError`, exit status "
     "2).  An error quotes at most a few dozen characters of a bad value."),
    ("Wrong status and messages",
     "An exception raised in a user's law is the user's error, not an "
     "internal one: `LawError` (a `ValueError`) names the law, the time and "
     "the exception (exit status 2); a law file calling `sys.exit` never makes a command "
     "succeed silently; `load_result` on a damaged file raises the "
     "documented `ValueError`; `sweep` and `simulate` share one validator "
     "(`rtol = 5` is refused by both)."),
]


def _trust_classes():
    """The classes of issue 22 and what the user gets in each."""
    lines = ["", "## Results you can trust: the classes and what you get", "",
             "Each class is tested at its root (`tests/test_grid_trust.py`, "
             "`tests/test_fast_cache.py` and the rows marked *class N* "
             "under issue 22 in the tables on this page).", ""]
    for i, (title, gets) in enumerate(TRUST_CLASSES, 1):
        lines.append(f"{i}. **{title}.** {gets}")
    return lines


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
                     f"`{c.phrase.replace('|', '/')}` |")
    lines += _classes_and_limits()
    lines += _trust_classes()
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
        lines.append(f"| `{c.entry}` | {c.what} | `{argv}` | `{c.phrase}` |")
    return "\n".join(lines) + "\n"
