"""``mc.tune(..., scheduler=...)`` / ``manipctl tune --scheduler``: each
generation evaluated on Dask as ``manipctl sweep`` runs a grid (issue 26)."""

from __future__ import annotations

import textwrap
import uuid

import numpy as np
import pytest

import manipctl as mc
from manipctl.cli import main
from manipctl.design import tune as tune_mod
from manipctl.grid import config as grid_config
from manipctl.grid.config import LawChanged

pytest.importorskip("distributed")


def _small(**kw):
    return mc.tune("inverse-dynamics", {"kp": [5.0, 200.0], "ki": [1.0, 500.0]},
                   scenarios=[{"payload": 0.0}, {"payload": 1.0}],
                   disturbance=(1.0, 0.5), t_final=4.0, seed=7, maxiter=2,
                   popsize=3, polish_evaluations=8, last=1.0, **kw)


@pytest.fixture(scope="module")
def plain():
    return _small()


@pytest.mark.parametrize("scheduler, workers", [("synchronous", None),
                                                ("synchronous", 3),
                                                ("threads", 2)])
def test_same_seed_same_gains_as_without_dask(plain, scheduler, workers):
    # every run is computed alone, so splitting a generation into tasks
    # changes no cost: the search takes the same path to the same gains
    r = _small(scheduler=scheduler, n_workers=workers)
    assert r.gains == plain.gains
    assert r.evaluated == plain.evaluated
    assert r.after == plain.after and r.history == plain.history
    assert r.routh_rejected == plain.routh_rejected


def _law_file(folder):
    helper = f"tune_helper_{uuid.uuid4().hex[:8]}"
    (folder / f"{helper}.py").write_text("FACTOR = 1.0\n")
    path = folder / "mylaw.py"
    path.write_text(textwrap.dedent(f"""
        import manipctl as mc
        import {helper} as helper

        @mc.control_law(name="pd-helper", gains={{"kp": 30.0, "kd": 10.0}})
        def pd_helper(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            return arm.gravity(q) + 1.0 * helper.FACTOR * (
                k.kp * (qd - q) + k.kd * (dqd - dq))
    """))
    return path


def test_a_worker_refuses_a_law_edited_after_the_start(tmp_path, monkeypatch):
    # the task carries the law as a grid does (file path + fingerprint); a
    # worker that loads the edited file stops the search, naming the file
    monkeypatch.syspath_prepend(str(tmp_path))
    path = _law_file(tmp_path)
    spec = f"{path}:pd_helper"
    law = mc.get_law(spec)
    cfg = tune_mod._law_config(law, 2, spec)
    assert cfg.law == spec and cfg.law_hash
    groups = tune_mod._groups_api([{}], {"t_final": 0.5}, 2)
    rest = (groups, 1, {"max_abs_error_last": 1.0}, 0.2, 0.01, {})
    cost, _ = tune_mod._population_task((cfg, rest), [{"kp": 30.0}])
    assert np.isfinite(cost).all()
    path.write_text(path.read_text().replace("1.0 *", "3.0 *"))
    monkeypatch.setattr(grid_config, "_LOADED", {})    # as in a new process
    with pytest.raises(LawChanged, match="mylaw.py changed.*mix two laws"):
        tune_mod._population_task((cfg, rest), [{"kp": 30.0}])


def test_the_search_stops_on_a_changed_law(monkeypatch):
    # a forged fingerprint stands for a law that differs on the workers:
    # LawChanged reaches the caller, it is never counted as a diverged run
    real = tune_mod._law_config

    def forged(*args):
        cfg = real(*args)
        import dataclasses
        return dataclasses.replace(cfg, law_hash="0" * 64)
    monkeypatch.setattr(tune_mod, "_law_config", forged)
    with pytest.raises(LawChanged, match="mix two laws"):
        _small(scheduler="synchronous")


@pytest.mark.parametrize("kw, match", [
    ({"scheduler": "thread"}, "scheduler must be one of synchronous, threads"),
    ({"scheduler": 3}, "scheduler must be one of"),
    ({"n_workers": 2}, "n_workers sizes a local Dask cluster"),
    ({"scheduler": "tcp://127.0.0.1:1", "n_workers": 2}, "n_workers sizes"),
    ({"scheduler": "threads", "n_workers": 0}, "n_workers must be from 1"),
    ({"connect_timeout": 5.0}, "connect_timeout bounds connecting"),
])
def test_bad_scheduler_arguments(kw, match):
    with pytest.raises(ValueError, match=match):
        _small(**kw)


def test_cli_scheduler(tmp_path, capsys):
    cfg = tmp_path / "tune.toml"
    cfg.write_text('law = "inverse-dynamics"\n[fixed]\nt_final = 4.0\n'
                   "disturbance = [1.0, 0.5]\n[grid]\npayload = [0.0, 1.0]\n"
                   "[output]\nlast = 1.0\n"
                   '[tune]\ngains = {kp = [5.0, 200.0], ki = [1.0, 500.0]}\n'
                   "seed = 7\nmaxiter = 2\npopsize = 3\npolish_evaluations = 8\n")
    out1, out2 = tmp_path / "a.toml", tmp_path / "b.toml"
    assert main(["tune", "--config", str(cfg), "--out", str(out1),
                 "--no-progress"]) == 0
    assert main(["tune", "--config", str(cfg), "--out", str(out2),
                 "--scheduler", "synchronous", "--workers", "2",
                 "--no-progress"]) == 0
    capsys.readouterr()
    assert out1.read_text() == out2.read_text()
    assert main(["tune", "--config", str(cfg), "--workers", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--workers sizes a local cluster" in err[0]
    assert main(["tune", "--config", str(cfg), "--scheduler", "thread"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "scheduler must be one of" in err[0]


@pytest.mark.slow
def test_worker_processes_give_the_same_gains(plain):
    # worker processes load the law by name, check its fingerprint and run
    # the compiled engine from the disk cache
    r = _small(scheduler="processes", n_workers=2)
    assert r.gains == plain.gains and r.evaluated == plain.evaluated
