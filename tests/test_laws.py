"""Every registered law through the same checks (issue 11).

Parametrized over :func:`manipctl.available_laws`, so a law added to the
registry (or by an installed plug-in) is checked without editing this file:

* it tracks the default reference (eq. 22) with ``d = 0`` on the nominal
  arm, to a bound justified per law below;
* the block and the fast engine agree to 1e-8 at tight tolerances;
* bad gains (negative, nan, an unknown name) are refused with one clear
  message, by the API and by the CLI (exit 2, one line);
* ``manipctl simulate --controller NAME`` runs it, with the law's state
  columns in the CSV, and ``manipctl laws`` lists it;
* its documentation entry exists.
"""

import csv
import math
from pathlib import Path

import numpy as np
import pytest

import manipctl as mc
from manipctl.cli import main

ROOT = Path(__file__).resolve().parent.parent
LAWS = mc.available_laws()
IDS = [law.name for law in LAWS]
TIGHT = dict(rtol=1e-11, atol=1e-12)

T_TRACK = 15.0

#: max |q - q_d| over the last 2 s of a 15 s run from rest, d = 0, nominal
#: arm and model.  Measured values in brackets.
TRACKING_BOUND = {
    # exact model, d = 0: the error obeys eq. 4 with no input, poles
    # -1, -1, -10; from |e(0)| = 0.5 it is ~0.5 (1 + t) e^-t, 1.6e-5 at
    # t = 13 s  [1.7e-5]
    "inverse-dynamics": 1e-4,
    # exact model: D sigma' = -(C + kd) sigma - dhat, dhat' = ki sigma is a
    # double pole near -1 for D ~ 1 (kd = 2, ki = 1), then q~ from sigma
    # with lam = 2: ~ t e^-t, 1e-5...1e-4 at 13 s  [7e-5]
    "lyapunov": 1e-3,
    # sampled unit-vector law (1 ms hold): sigma chatters in a band
    # ~ kd T ||D^-1|| ~ 2e-3 * 5, q~ ~ band / lam  [3e-3]
    "discontinuous": 1e-2,
    # no feedforward: the missing D qd'' + C qd' (~0.6 N m at 1 rad/s)
    # through the PD loop, ~0.6 / kp = 6e-3  [6e-3]
    "pd-gravity": 2e-2,
    # as PD + G: the integral removes the mean only, not the periodic part
    # [6e-3]
    "pid-gravity": 2e-2,
    # exact model, but the start-up transient drives the estimates along the
    # weakly excited directions of the regressor (see the law's docs) and
    # they come back slowly; the error is that of a 0.1-0.2 N m mismatch
    # [1.3e-2]
    "slotine-li-adaptive": 5e-2,
}
#: A law this file does not know (a plug-in): a tenth of the reference's
#: amplitude.
DEFAULT_BOUND = 0.05


def state_stack(res):
    return np.vstack([res.q, res.dq, res.controller_states])


# -- tracking --------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("law", LAWS, ids=IDS)
def test_tracks_the_default_reference(law):
    res = mc.simulate(law, t_final=T_TRACK)
    assert not res.diverged
    err = max(res.summary(last=2.0)["max_abs_error_last"])
    bound = TRACKING_BOUND.get(law.name, DEFAULT_BOUND)
    assert err < bound, f"{law.name}: max |error| last 2 s = {err:.3g}"
    # and it did track: the error is far below where it started (0.5 rad)
    assert err < 0.1 * np.abs(res.error[:, 0]).max()


def test_every_built_in_law_has_a_justified_bound():
    built_in = [law.name for law in LAWS
                if law.torque.__module__.startswith("manipctl.")]
    assert set(built_in) <= set(TRACKING_BOUND), \
        "add a tracking bound (with its justification) for the new law"


# -- engines ----------------------------------------------------------------

@pytest.mark.parametrize("law", LAWS, ids=IDS)
def test_block_and_fast_agree(law):
    kw = dict(disturbance=(1.0, 0.5), payload=0.2, t_final=3.0, **TIGHT)
    a = mc.simulate(law, engine="block", **kw)
    b = mc.simulate(law, engine="fast", **kw)
    # ('fast-sampled' for a law run in the zero-order-hold loop)
    assert b.engine.startswith("fast"), f"{law.name} ran on {b.engine}"
    assert a.t.shape == b.t.shape
    np.testing.assert_allclose(a.t, b.t, rtol=0, atol=1e-12)
    assert a.controller_state_names == b.controller_state_names
    gap = np.max(np.abs(state_stack(a) - state_stack(b)), axis=0)
    if law.is_sampled(law.default_gains):
        # A switching law amplifies round-off once sigma reaches the
        # switching surface: d(sigma/|sigma|)/d sigma ~ 1/|sigma|, and the
        # sampled law (c) chatters with |sigma| ~ 1e-4 from t = 1.23 s here,
        # so 1e-16 differences in the arithmetic become ~1e-7 (measured
        # 1.6e-7).  Before that the engines agree to round-off.
        early = a.t < 1.0
        assert gap[early].max() < 1e-8, gap[early].max()
        assert gap.max() < 1e-6, f"{law.name}: {gap.max():.3g}"
    else:
        assert gap.max() < 1e-8, f"{law.name}: block and fast differ by {gap.max():.3g}"
        assert np.max(np.abs(a.u - b.u)) < 1e-6
    assert a.diverged == b.diverged


# -- gains ------------------------------------------------------------------

def _bad_gain_cases():
    for law in LAWS:
        for g in law.gain_names:
            yield pytest.param(law, {g: -1.0}, f"gain {g} must be",
                               id=f"{law.name}-{g}-negative")
            yield pytest.param(law, {g: math.nan}, f"gain {g} must be finite",
                               id=f"{law.name}-{g}-nan")
        yield pytest.param(law, {"no_such_gain": 1.0},
                           f"unknown gain 'no_such_gain' for law "
                           f"{law.name!r}", id=f"{law.name}-unknown")


@pytest.mark.parametrize("law, gains, phrase", list(_bad_gain_cases()))
def test_bad_gains_are_refused(law, gains, phrase):
    with pytest.raises(ValueError) as info:
        mc.simulate(law, gains=gains, t_final=0.1)
    msg = str(info.value)
    assert phrase in msg and "\n" not in msg
    if "unknown" in phrase:
        assert ", ".join(law.gain_names) in msg  # says what is allowed
    with pytest.raises(ValueError):
        law.validate_gains(gains)


@pytest.mark.parametrize("law", LAWS, ids=IDS)
def test_bad_gains_on_the_command_line(law, capsys):
    g = law.gain_names[0]
    for value in ("-1", "nan"):
        status = main(["simulate", "--law", law.name, "--gains",
                       f"{g}={value}", "--t-final", "0.1"])
        err = capsys.readouterr().err.strip()
        assert status == 2, err
        assert len(err.splitlines()) == 1 and g in err, err
    status = main(["simulate", "--law", law.name, "--gains",
                   "no_such_gain=1", "--t-final", "0.1"])
    err = capsys.readouterr().err.strip()
    assert status == 2 and len(err.splitlines()) == 1
    assert "no_such_gain" in err


@pytest.mark.parametrize("law", LAWS, ids=IDS)
def test_default_gains_are_valid_and_complete(law):
    assert law.validate_gains() == law.default_gains
    assert tuple(law.default_gains) == law.gain_names
    k = law.gains_tuple(law.default_gains)
    assert tuple(k) == tuple(law.default_gains.values())


# -- command line -------------------------------------------------------------

@pytest.mark.parametrize("law", LAWS, ids=IDS)
def test_cli_runs_it(law, tmp_path, capsys):
    out = tmp_path / "run.csv"
    status = main(["simulate", "--law", law.name, "--t-final", "1",
                   "--csv", str(out)])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert law.name in captured.out
    with open(out) as fh:
        rows = [r for r in csv.reader(fh) if not r[0].startswith("#")]
    header, ns = rows[0], law.n_states(2)
    assert header[:11] == ["t", "q1", "q2", "dq1", "dq2", "qd1", "qd2",
                           "dqd1", "dqd2", "u1", "u2"]
    assert header[11:] == law.column_names(2)  # the law's states, z1, z2, ...
    assert len(header) == 11 + ns
    # a sampled law is written at its sample rate (1 kHz by default) so the
    # switching shows; a continuous one at 100 rows per second
    rows_per_s = 1000 if law.is_sampled(law.default_gains) else 100
    assert len(rows) == 1 + rows_per_s + 1
    data = np.array(rows[1:], dtype=float)
    np.testing.assert_allclose(np.diff(data[:, 0]), 1.0 / rows_per_s, rtol=1e-6)
    # the CSV holds the API's run
    res = mc.simulate(law, t_final=1.0, t_eval=data[:, 0])
    np.testing.assert_allclose(data[:, 1], res.q[0], rtol=1e-8, atol=1e-10)


def test_laws_command_lists_every_law(capsys):
    assert main(["laws"]) == 0
    out = capsys.readouterr().out
    for law in LAWS:
        assert law.name in out
        for g in law.gain_names:
            assert g in out


# -- documentation ------------------------------------------------------------

DOC_PAGES = [ROOT / "docs" / "guide" / "controllers.md",
             ROOT / "docs" / "guide" / "custom-law.md"]


@pytest.mark.parametrize("law", LAWS, ids=IDS)
def test_docs_entry_exists(law):
    text = "".join(p.read_text(encoding="utf-8") for p in DOC_PAGES
                   if p.exists())
    assert f"`{law.name}`" in text, \
        f"{law.name} is not documented in docs/guide/controllers.md"
    for g in law.gain_names:
        assert g in text


# -- beyond the paper: what each added law claims -----------------------------

from manipctl.laws.adaptive import regressor  # noqa: E402

SETPOINT = mc.SetPoint((0.8, -0.5))


def test_pd_gravity_converges_to_a_set_point():
    """Takegaki-Arimoto: PD + G is globally asymptotically stable at a set
    point with d = 0, and V = q'D q'/2 + kp |q~|^2 / 2 never increases."""
    law = mc.get_law("pd-gravity")
    kp = law.default_gains["kp"]
    res = mc.simulate(law, reference=SETPOINT, t_final=10.0,
                      initial_state=(-0.5, 1.0, 0.5, -1.0), **TIGHT)
    assert np.abs(res.error[:, -1]).max() < 1e-9
    assert np.abs(res.dq[:, -1]).max() < 1e-8
    arm = mc.ArmParams()
    V = np.array([0.5 * dq @ mc.mass_matrix(arm, q) @ dq + 0.5 * kp * e @ e
                  for q, dq, e in zip(res.q.T, res.dq.T, res.error.T)])
    assert V[0] > 100.0
    assert np.all(np.diff(V) <= 1e-9 * V[0])


def test_pd_gravity_set_point_offset_is_d_over_kp():
    law = mc.get_law("pd-gravity")
    d = np.array([1.0, 0.5])
    res = mc.simulate(law, reference=SETPOINT, disturbance=d, t_final=10.0,
                      **TIGHT)
    np.testing.assert_allclose(res.error[:, -1], d / law.default_gains["kp"],
                               rtol=1e-7)


def test_pid_gravity_removes_the_set_point_offset():
    """The integral removes d / kp; its slow pole is near -ki / kp."""
    d = np.array([1.0, 0.5])
    res = mc.simulate("pid-gravity", reference=SETPOINT, disturbance=d,
                      t_final=80.0)
    offset = d / 100.0
    # e^{-0.05 * 80} ~ 0.02 of the offset, with margin for D(q) ~ 1.5
    assert np.all(np.abs(res.error[:, -1]) < 0.1 * offset)
    np.testing.assert_allclose(res.state("z")[:, -1] * 5.0, -d, rtol=0.05)


def test_regressor_identity_at_random_states(rng):
    """D(q) v + C(q, dq) w + G(q) = Y(q, dq, w, v) a for any arm."""
    arms = [mc.ArmParams(), mc.ArmParams().with_payload(0.5),
            mc.ArmParams(m1=2.0, m2=0.7, I1=0.1, I2=0.05, l1=0.8, l2=0.6,
                         lc1=0.3, lc2=0.5, g=9.0, payload=0.3)]
    for arm in arms:
        a = np.array(arm.lumped())
        for _ in range(50):
            q, dq, w, v = rng.uniform(-3, 3, size=(4, 2))
            lhs = (mc.mass_matrix(arm, q) @ v
                   + mc.coriolis_matrix(arm, q, dq) @ w + mc.gravity(arm, q))
            np.testing.assert_allclose(regressor(q, dq, w, v) @ a, lhs,
                                       rtol=1e-12, atol=1e-12)
            # and the model interface the laws see (arm.mass, ...) agrees
            np.testing.assert_allclose(
                regressor(q, dq, w, v) @ a,
                arm.mass(q) @ v + arm.coriolis(q, dq) @ w + arm.gravity(q),
                rtol=1e-12, atol=1e-12)
    # the columns are what the module says: b1 multiplies (cos q1, 0)
    q = np.array([0.3, -0.7])
    Y = regressor(q, np.zeros(2), np.zeros(2), np.zeros(2))
    np.testing.assert_allclose(Y[:, 3], [np.cos(0.3), 0.0])
    np.testing.assert_allclose(Y[:, 4], [np.cos(-0.4)] * 2)
    np.testing.assert_array_equal(Y[:, :3], 0.0)


PAYLOAD, D_TRUE = 0.5, np.array([1.0, 0.5])
T_ADAPT = 30.0
A_TRUE = np.array(mc.ArmParams().with_payload(PAYLOAD).lumped())
A_MODEL = np.array(mc.ArmParams().lumped())
PERIOD = 2 * np.pi


def parameter_error(res):
    """(a_model + ahat - a_true, dhat - d) over time, shape (7, N)."""
    return np.vstack([A_MODEL[:, None] + res.state("ahat") - A_TRUE[:, None],
                      res.dhat - D_TRUE[:, None]])


def excitation(reference, t0=0.0, t1=PERIOD, m=2000):
    """mean over the reference of Phi^T Phi, Phi = [Y(q_d, q_d', q_d', q_d''), -I]."""
    M = np.zeros((7, 7))
    for t in np.linspace(t0, t1, m, endpoint=False):
        qd, dqd, ddqd = (np.asarray(x, dtype=float) for x in reference.evaluate(t))
        phi = np.hstack([regressor(qd, dqd, dqd, ddqd), -np.eye(2)])
        M += phi.T @ phi / m
    return M


@pytest.fixture(scope="module")
def adaptive_payload_run():
    return mc.simulate("slotine-li-adaptive", payload=PAYLOAD,
                       disturbance=D_TRUE, t_final=T_ADAPT)


@pytest.mark.slow
def test_adaptive_tracks_an_unknown_payload_where_c_fails(adaptive_payload_run):
    res = adaptive_payload_run
    kw = dict(payload=PAYLOAD, disturbance=D_TRUE, t_final=T_ADAPT)
    err = max(res.summary()["max_abs_error_last"])
    err_b = max(mc.simulate("lyapunov", **kw).summary()["max_abs_error_last"])
    err_c = max(mc.simulate("discontinuous", **kw)
                .summary()["max_abs_error_last"])
    # measured: 0.025 (adaptive), 0.065 (b), 1.12 (c)
    assert err < 0.04
    assert err < err_c / 20
    assert err < err_b / 2
    # and it converged: the last period is far below the first
    first = np.abs(res.error[:, res.t < PERIOD]).max()
    assert err < 0.1 * first


def mismatch(res):
    """The torque mismatch Y a_err - d_err along the trajectory (N m)."""
    lam = res.gains["lam"]
    th = parameter_error(res)
    ref = mc.paper_reference()
    out = np.empty_like(res.q)
    for j, t in enumerate(res.t):
        _, _, ddqd = ref.evaluate(t)
        e, de = res.error[:, j], res.derror[:, j]
        Y = regressor(res.q[:, j], res.dq[:, j], res.dqd[:, j] - lam * e,
                      np.asarray(ddqd) - lam * de)
        out[:, j] = Y @ th[:5, j] - th[5:, j]
    return out


def test_adaptive_torque_mismatch_goes_to_zero(adaptive_payload_run):
    """What the theory guarantees: Y a_err - d_err -> 0 along the motion."""
    res = adaptive_payload_run
    m = mismatch(res)
    first = np.abs(m[:, res.t < PERIOD]).max()
    last = np.abs(m[:, res.t > res.t[-1] - PERIOD]).max()
    assert first > 3.0            # the payload and d: several N m
    assert last < 0.1 * first     # measured 0.24 N m vs 4.3 N m


def test_adaptive_well_excited_parameters_converge(adaptive_payload_run):
    """On the paper's sinusoid the estimates converge in the excited
    subspace; the gravity constants and d trade off along the weak one."""
    res = adaptive_payload_run
    w, V = np.linalg.eigh(excitation(mc.paper_reference()))
    # the documented spread: 1e-3 ... 3.1
    assert w[0] < 2e-3 and 2.5 < w[-1] < 3.5
    strong = V[:, w > 0.1]
    assert strong.shape[1] == 4
    th = parameter_error(res)
    start, end = np.linalg.norm(strong.T @ th[:, 0]), np.linalg.norm(strong.T @ th[:, -1])
    assert end < 0.05 * start     # measured 2.2 -> 0.04
    # the weakest direction is b1 against d1 (gravity of link 1 vs d1)
    weak = V[:, 0]
    assert abs(weak[3]) > 0.6 and abs(weak[5]) > 0.6
    # ... and along it the estimate has not converged in 30 s (the docs say
    # so): dhat1 is far from d1 while the mismatch is small
    assert abs(th[5, -1]) > 0.5


@pytest.mark.slow
def test_adaptive_parameters_converge_under_a_rich_motion():
    """Amplitude 1.5 rad excites every parameter: all seven converge."""
    ref = mc.Sinusoid(amplitude=(1.5, 1.5), omega=(1.0, 1.0),
                      phase=(0.0, np.pi / 2))
    assert np.linalg.eigvalsh(excitation(ref))[0] > 0.05   # vs 1e-3
    qd, dqd, _ = ref.evaluate(0.0)
    res = mc.simulate("slotine-li-adaptive", payload=PAYLOAD,
                      disturbance=D_TRUE, t_final=120.0, reference=ref,
                      initial_state=(*qd, *dqd), rtol=1e-7, atol=1e-9)
    th = parameter_error(res)
    rel = np.abs(th[:, -1]) / np.concatenate([A_TRUE, D_TRUE])
    assert rel.max() < 0.05, rel          # measured 2.5 %
    rel_start = np.abs(th[:, 0]) / np.concatenate([A_TRUE, D_TRUE])
    assert rel_start.max() > 0.9          # from the nominal model, dhat = 0
    assert max(res.summary()["max_abs_error_last"]) < 0.01   # measured 3e-3


# --- gain units ---------------------------------------------------------------

def _inverse_seconds(unit):
    """The power k of a unit written ``1/s``, ``1/s²``, ``1/s³``."""
    powers = {"1/s": 1, "1/s²": 2, "1/s³": 3}
    assert unit in powers, unit
    return powers[unit]


def test_units_of_law_a_scale_its_error_poles_with_time():
    # Eq. 6's poles are rates: measuring time in units c times longer
    # multiplies each pole by c, which a gain of unit 1/s^k must follow as
    # c^k.  So the declared units are checked against the error dynamics.
    law = mc.get_law("inverse-dynamics")
    assert set(law.units) == set(law.gain_names)
    c = 3.0
    base = {"kd": 6.0, "kp": 11.0, "ki": 6.0}     # poles -1, -2, -3: simple
    scaled = {g: v * c ** _inverse_seconds(law.units[g]) for g, v in base.items()}
    p0 = np.sort_complex(law.error_tf(base).poles())
    p1 = np.sort_complex(law.error_tf(scaled).poles())
    np.testing.assert_allclose(p1, c * p0, rtol=1e-10)


def test_gain_label_names_the_unit_or_only_the_gain():
    adaptive = mc.get_law("slotine-li-adaptive")
    assert mc.get_law("inverse-dynamics").gain_label("kp") == "kp (1/s²)"
    assert adaptive.gain_label("gamma") == "gamma"          # no single unit
    assert adaptive.gain_label("kd") == "kd (N m s/rad)"
    with pytest.raises(ValueError, match="not a gain of law 'inverse-dynamics'"):
        mc.get_law("inverse-dynamics").gain_label("lam")
    # every registered law's units name only its gains
    for law in mc.available_laws():
        assert set(law.units) <= set(law.gain_names), law.name
