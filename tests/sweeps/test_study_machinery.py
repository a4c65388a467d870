"""Storages, study creation/continuation, samplers, stale-trial retry and sensitivity outputs."""

from __future__ import annotations

import json
import os
import time

import optuna
import pytest
from optuna.trial import TrialState

from ampbench.core.errors import UserError
from ampbench.sweeps.config import SweepConfig
from ampbench.sweeps.sensitivity import check_importance, write_sensitivity
from ampbench.sweeps.space import parse_space
from ampbench.sweeps.storage import open_storage, resolve_url, update_meta
from ampbench.sweeps.study import budget_state, check_settings, create_study, load_study, make_sampler
from ampbench.sweeps.worker import next_action, open_sweep_storage

pytestmark = pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning")

SPACE = {"x": {"type": "float", "low": -2.0, "high": 2.0}, "y": {"type": "float", "low": -2.0, "high": 2.0}}


def _cfg(**kw) -> SweepConfig:
    return SweepConfig(**{"name": "toy", "params": SPACE, "n_startup_trials": 2, **kw})


@pytest.mark.parametrize(
    "url",
    [
        "sqlite:////nonexistent_dir_ampbench/x.db",
        "nosuchdb://host/db",
        "postgresql://user@127.0.0.1:1/db",
        "journal:/nonexistent_dir_ampbench/j.log",
    ],
)
def test_unreachable_storage_is_a_one_line_user_error(url, tmp_path):
    with pytest.raises(UserError, match="unreachable") as e:
        open_storage(url)
    assert "\n" not in str(e.value)


def test_default_storage_is_sqlite_in_the_sweep_folder(tmp_path):
    assert resolve_url(None, tmp_path) == f"sqlite:///{tmp_path.resolve()}/study.db"
    assert resolve_url("journal:/x/j.log", tmp_path) == "journal:/x/j.log"


@pytest.mark.parametrize("kind", ["sqlite", "journal"])
def test_study_is_continued_and_keeps_params(kind, tmp_path):
    url = f"sqlite:///{tmp_path}/s.db" if kind == "sqlite" else f"journal:{tmp_path}/s.log"
    cfg, space = _cfg(), parse_space(SPACE)
    for _ in range(2):  # the second creation loads the same study
        study = create_study(cfg, open_storage(url), space)
        study.optimize(
            lambda t: -(t.suggest_float("x", -2, 2) ** 2) - 0.01 * t.suggest_float("y", -2, 2), n_trials=2
        )
    again = load_study(cfg, open_storage(url), space, worker=1)
    assert len(again.trials) == 4 and all(set(t.params) == {"x", "y"} for t in again.trials)
    assert "task_reward" in again.user_attrs["objective"]


def test_sampler_seeds_differ_per_worker_and_repeat_per_seed():
    cfg, space = _cfg(sampler="random"), parse_space(SPACE)

    def first(worker):
        s = optuna.create_study(sampler=make_sampler(cfg, space, worker))
        return s.ask().suggest_float("x", -2, 2)

    assert first(0) == first(0) and first(0) != first(1)
    grid = _cfg(sampler="grid", params={"a": [1, 2], "b": {"type": "int", "low": 0, "high": 2}})
    assert make_sampler(grid, parse_space(grid.params))._n_min_trials == 6


def test_settings_that_cannot_work_are_rejected():
    space = parse_space(SPACE)
    for bad in (
        dict(sampler="bayes"),
        dict(pruner="asha"),
        dict(direction="up"),
        dict(sampler="grid"),
        dict(seeds_per_trial=0),
    ):
        with pytest.raises(UserError):
            check_settings(_cfg(**bad), space)
    with pytest.raises(UserError):
        check_importance("shap")


def test_stale_trial_of_a_dead_worker_is_failed_and_retried(tmp_path):
    cfg = _cfg(heartbeat_interval=1, grace_period=1, max_retry=1)
    url = f"sqlite:///{tmp_path}/s.db"
    space = parse_space(SPACE)
    study = create_study(cfg, open_sweep_storage(cfg, url), space)
    run_dir = tmp_path / "trial_0"
    run_dir.mkdir()
    (run_dir / "meta.json").write_text(json.dumps({"status": "running"}))
    # A trial that started (one heartbeat) and whose worker then vanished.
    dead = study.ask()
    dead.suggest_float("x", -2, 2)
    dead.set_user_attr("run_dirs", [str(run_dir)])
    study._storage.record_heartbeat(dead._trial_id)
    assert next_action(study, budget=1, can_wait=True) == "wait"
    time.sleep(2.5)
    optuna.storages.fail_stale_trials(study)
    states = [t.state for t in study.get_trials()]
    assert states == [TrialState.FAIL, TrialState.WAITING]
    assert json.loads((run_dir / "meta.json").read_text())["status"] == "interrupted"
    assert budget_state(study) == (1, 1, 0)
    assert next_action(study, budget=1, can_wait=True) == "run"
    study.optimize(lambda t: t.suggest_float("x", -2, 2), n_trials=1)
    retry = study.get_trials()[1]
    assert retry.state == TrialState.COMPLETE and retry.params["x"] == study.get_trials()[0].params["x"]
    assert next_action(study, budget=1, can_wait=True) == "stop"


def test_update_meta_only_touches_matching_status(tmp_path):
    (tmp_path / "meta.json").write_text(json.dumps({"status": "completed"}))
    assert not update_meta(tmp_path, {"status": "interrupted"}, only_if_status="running")
    assert update_meta(tmp_path, {"sweep": {"trial": 3}})
    assert json.loads((tmp_path / "meta.json").read_text()) == {"status": "completed", "sweep": {"trial": 3}}
    assert not update_meta(tmp_path / "missing", {"a": 1})


def test_sensitivity_outputs_rank_the_parameter_that_matters(tmp_path):
    cfg = _cfg(sampler="random", top_k=3)
    study = create_study(cfg, open_storage(f"sqlite:///{tmp_path}/s.db"), parse_space(SPACE))

    def objective(t):
        x, y = t.suggest_float("x", -2, 2), t.suggest_float("y", -2, 2)
        t.set_user_attr("raw", [x])
        return -(x**2) + 0.001 * y

    study.optimize(objective, n_trials=30)
    study.optimize(lambda t: 1 / 0, n_trials=1, catch=(ZeroDivisionError,))
    out = write_sensitivity(study, tmp_path, cfg)
    imp = json.loads((tmp_path / "importances.json").read_text())
    assert imp["x"] > imp["y"]
    for name in ("slice.png", "parallel_coordinate.png", "importances.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    md = out["md"].read_text()
    best = max((t for t in study.trials if t.state == TrialState.COMPLETE), key=lambda t: t.value)
    assert f"| {best.number} | {best.value:.4g} |" in md and "COMPLETE 30" in md and "FAIL 1" in md
    assert md.count("\n| ") == 2 + 1 + 3 + 1  # importances header+2 rows, best header + 3 rows


def test_sensitivity_with_too_few_trials_says_so(tmp_path):
    cfg = _cfg()
    study = create_study(cfg, open_storage(f"sqlite:///{tmp_path}/s.db"), parse_space(SPACE))
    out = write_sensitivity(study, tmp_path, cfg)
    assert "at least 2 completed trials (have 0)" in out["md"].read_text()
    assert not (tmp_path / "importances.json").exists()


def test_storage_password_stays_out_of_sweep_yaml_and_meta(tmp_path, monkeypatch):
    from ampbench.core.provenance import command
    from ampbench.sweeps.config import SweepConfig
    from ampbench.sweeps.worker import PASSWORD_ENV, STORAGE_ENV, read_spec, storage_with_secret, write_spec

    url = "postgresql://bob:s3cr3t@db.example:5432/optuna"
    path = write_spec(tmp_path, SweepConfig(name="s", storage=url), url, ["algo=sac"])
    assert "s3cr3t" not in path.read_text() and (path.stat().st_mode & 0o777) == 0o600
    _, stored, _ = read_spec(tmp_path)
    assert stored == "postgresql://bob:***@db.example:5432/optuna"
    monkeypatch.delenv(STORAGE_ENV, raising=False)
    monkeypatch.delenv(PASSWORD_ENV, raising=False)
    with pytest.raises(UserError, match=PASSWORD_ENV):
        storage_with_secret(stored)
    monkeypatch.setenv(STORAGE_ENV, url)
    assert storage_with_secret(stored) == url
    monkeypatch.delenv(STORAGE_ENV)
    monkeypatch.setenv(PASSWORD_ENV, "other")
    assert storage_with_secret(stored) == "postgresql://bob:other@db.example:5432/optuna"
    monkeypatch.setenv("AMPBENCH_COMMAND", f"ampbench sweep storage={url}")
    assert "s3cr3t" not in command() and "bob:***@db.example" in command()


def test_journal_trial_of_a_dead_worker_goes_back_to_waiting(tmp_path):
    import socket
    import subprocess
    import sys

    from ampbench.sweeps.worker import requeue_dead_trials

    storage = optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(tmp_path / "j.log"))
    )
    study = optuna.create_study(storage=storage, study_name="j")
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    dead, alive = study.ask(), study.ask()
    dead.suggest_float("x", 0, 1)
    dead.set_user_attr("worker", f"{socket.gethostname()}:{proc.pid}")
    alive.set_user_attr("worker", f"{socket.gethostname()}:{os.getpid()}")
    assert requeue_dead_trials(study) == [dead.number]
    states = {t.number: t.state for t in study.get_trials()}
    assert states == {dead.number: TrialState.WAITING, alive.number: TrialState.RUNNING}
    again = study.ask()  # the next worker takes it, with its parameters
    assert again.number == dead.number and again.suggest_float("x", 0, 1) == dead.params["x"]
