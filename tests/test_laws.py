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
    assert b.engine == "fast", f"{law.name} did not run on the fast engine"
    assert a.t.shape == b.t.shape
    np.testing.assert_allclose(a.t, b.t, rtol=0, atol=1e-12)
    assert a.controller_state_names == b.controller_state_names
    dx = np.max(np.abs(state_stack(a) - state_stack(b)))
    assert dx < 1e-8, f"{law.name}: block and fast differ by {dx:.3g}"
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
                           f"unknown gain 'no_such_gain' for controller "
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
        status = main(["simulate", "--controller", law.name, "--gains",
                       f"{g}={value}", "--t-final", "0.1"])
        err = capsys.readouterr().err.strip()
        assert status == 2, err
        assert len(err.splitlines()) == 1 and g in err, err
    status = main(["simulate", "--controller", law.name, "--gains",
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
    status = main(["simulate", "--controller", law.name, "--t-final", "1",
                   "--csv", str(out)])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert law.name in captured.out
    with open(out) as fh:
        rows = list(csv.reader(fh))
    header, ns = rows[0], law.n_states(2)
    assert header[:9] == ["t", "q1", "q2", "dq1", "dq2", "q1_des", "q2_des",
                          "u1", "u2"]
    assert header[9:] == law.column_names(2)  # the law's states, z1, z2, ...
    assert len(header) == 9 + ns
    assert len(rows) == 1 + 101
    # the CSV holds the API's run
    res = mc.simulate(law, t_final=1.0)
    data = np.array(rows[1:], dtype=float)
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
