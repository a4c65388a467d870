"""Real sweeps: short SAC runs on Pendulum-v1 through `ampbench sweep` (and its Python API)."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import optuna
import pytest
from optuna.trial import TrialState

from ampbench.commands.cmd_sweep import sweep_platform
from ampbench.core.runstore import read_metrics as read_run_metrics
from tests.conftest import SWEEP_TRIAL

pytestmark = [pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning"), pytest.mark.slow]

# The cheap real objective: 60 steps of a small SAC on Pendulum (40 updates; seconds per trial
# on an idle CPU core).
TRIAL = SWEEP_TRIAL


def sweep_cli(folder: Path, *extra: str, cwd: Path, wait: bool = True, steps: int = 60, timeout: float = 900):
    """`ampbench sweep sweep=pendulum_smoke` into ``folder``; a Popen when wait is False."""
    cmd = [
        sys.executable,
        "-m",
        "ampbench.commands.cli",
        "sweep",
        "sweep=pendulum_smoke",
        f"sweep.folder={folder}",
        "sweep.heartbeat_interval=2",
        "sweep.grace_period=10",
        f"total_env_steps={steps}",
        *TRIAL,
        *extra,
    ]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    if not wait:
        return subprocess.Popen(
            cmd, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def load(folder: Path) -> optuna.Study:
    return optuna.load_study(study_name="pendulum_smoke", storage=f"sqlite:///{folder}/study.db")


def meta(run_dir) -> dict:
    return json.loads((Path(run_dir) / "meta.json").read_text())


def digest(folder: Path) -> dict:
    """Content hashes of the files that say what the study is."""
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest()
        for p in (folder / "study.db", folder / "sweep.yaml")
    }


@pytest.fixture(scope="module")
def done_sweep(tmp_path_factory):
    """A finished 2-worker, 3-trial sweep."""
    root = tmp_path_factory.mktemp("sweep2")
    folder = root / "sweep"
    proc = sweep_cli(folder, "workers=2", "sweep.n_trials=3", "sweep.pruner=none", cwd=root)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-5000:]
    return folder, proc


def test_two_workers_complete_every_trial(done_sweep):
    folder, proc = done_sweep
    study = load(folder)
    trials = study.get_trials()
    # Parallel workers may overshoot n_trials by workers - 1 (they check the budget, then ask).
    assert len(trials) in (3, 4) and all(t.state == TrialState.COMPLETE for t in trials)
    names = {"algo.actor_lr", "algo.critic_lr", "algo.tau", "algo.init_alpha", "algo.batch_size"}
    workers = set()
    for t in trials:
        assert set(t.params) == names
        (run_dir,) = t.user_attrs["run_dirs"]
        assert Path(run_dir).name == f"trial_{t.number}"
        m = meta(run_dir)
        assert m["status"] == "completed"
        assert m["sweep"]["study"] == "pendulum_smoke" and m["sweep"]["trial"] == t.number
        assert m["tags"] == {"sweep": "pendulum_smoke", "trial": str(t.number)}
        cfg = (Path(run_dir) / "config.yaml").read_text()
        assert f"actor_lr: {t.params['algo.actor_lr']}" in cfg
        assert 0.0 <= t.value <= 1.0 and t.intermediate_values
        workers.add(t.user_attrs["worker_pid"])
    assert len(workers) == 2  # both worker processes ran trials
    md = (folder / "sensitivity.md").read_text()
    assert f"COMPLETE {len(trials)}" in md and "## Best trials" in md
    assert (folder / "slice.png").exists() and (folder / "parallel_coordinate.png").exists()
    assert f"study pendulum_smoke: COMPLETE {len(trials)}" in proc.stdout
    for t in trials:  # the parent prints a line per trial its workers finish
        assert f"trial {t.number}: COMPLETE value={t.value:.4g} " in proc.stdout


@pytest.mark.parametrize(
    "bad, words",
    [
        (["+sweep.params.algo.no_such_lr={type:float,low:0.1,high:1.0}"], "no_such_lr"),
        (["sweep.params.algo.tau.high=0.001"], "empty range"),
        (["storage=postgresql://nobody@127.0.0.1:1/none"], "unreachable"),
        (["sweep.sampler=bayes"], "sampler"),
    ],
)
def test_bad_input_exits_2_and_leaves_the_study_untouched(done_sweep, bad, words):
    folder, _ = done_sweep
    before = digest(folder)
    proc = sweep_cli(folder, *bad, cwd=folder.parent)
    assert proc.returncode == 2, proc.stderr[-3000:]
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ampbench: error:") and words in err[0]
    assert digest(folder) == before


def test_sigkill_of_a_worker_loses_no_other_trial_and_rerun_continues(tmp_path):
    folder = tmp_path / "sweep"
    # Longer trials (300 steps, a metrics row every 20), and the victim is taken at one of its first ten
    # rows: it is surely mid-training. Not at its first row only: a poll of the study can miss it.
    proc = sweep_cli(
        folder, "workers=2", "sweep.n_trials=3", "sweep.pruner=none", cwd=tmp_path, wait=False, steps=300
    )
    victim = None
    deadline = time.time() + 600
    while victim is None and time.time() < deadline and proc.poll() is None:
        time.sleep(0.3)
        if not (folder / "sweep.yaml").exists():  # written once the study exists
            continue
        trials = load(folder).get_trials()
        running = [
            t
            for t in trials
            if t.state == TrialState.RUNNING
            and "worker_pid" in t.user_attrs
            and 20 <= max(t.intermediate_values, default=0) <= 200
        ]
        if running:
            victim = running[0]
            os.kill(victim.user_attrs["worker_pid"], signal.SIGKILL)
    assert victim is not None, "no running trial seen"
    out, _ = proc.communicate(timeout=900)
    assert proc.returncode == 1 and "stopped abnormally" in out, out[-3000:]
    trials = load(folder).get_trials()
    killed = trials[victim.number]
    assert killed.state == TrialState.FAIL
    assert meta(killed.user_attrs["run_dirs"][0])["status"] == "interrupted"
    retry = [t for t in trials if t.system_attrs.get("failed_trial") == killed.number]
    assert len(retry) == 1 and retry[0].params == killed.params and retry[0].state == TrialState.COMPLETE
    others = [t for t in trials if t.number != killed.number]
    assert len(others) in (3, 4) and all(t.state == TrialState.COMPLETE for t in others)
    again = sweep_cli(
        folder, "workers=1", f"sweep.n_trials={len(others) + 1}", "sweep.pruner=none", cwd=tmp_path
    )
    assert again.returncode == 0, again.stderr[-3000:]
    after = load(folder).get_trials()
    assert len(after) == len(trials) + 1 and after[-1].state == TrialState.COMPLETE


def test_sigterm_of_a_sweep_leaves_its_trial_waiting_and_the_rerun_resumes_its_run(tmp_path):
    """One worker in the CLI process: SIGTERM checkpoints the trial's run; the trial is not FAIL."""
    folder = tmp_path / "sweep"
    args = ("workers=1", "sweep.n_trials=1", "sweep.pruner=none", "log.checkpoint_interval=20")
    proc = sweep_cli(folder, *args, cwd=tmp_path, wait=False, steps=400)
    run = folder / "trial_0"
    deadline = time.time() + 600
    while time.time() < deadline and not (
        (run / "metrics.csv").exists() and (run / "checkpoints/last.pt").exists()
    ):
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 130, out[-3000:]
    (trial,) = load(folder).get_trials()
    assert trial.state == TrialState.WAITING and meta(run)["status"] == "interrupted"
    again = sweep_cli(folder, *args, cwd=tmp_path, steps=400)
    assert again.returncode == 0, again.stderr[-3000:]
    (trial,) = load(folder).get_trials()
    assert (
        trial.state == TrialState.COMPLETE
        and meta(run)["status"] == "completed"
        and "resumed_at" in meta(run)
    )
    steps = [r["step"] for r in read_run_metrics(run / "metrics.csv")]
    assert steps == list(range(20, 401, 20))  # resumed: no row lost or repeated


def _prepare(folder: Path, *extra: str):
    from ampbench.sweeps.runner import prepare

    return prepare(
        ["sweep=pendulum_smoke", f"sweep.folder={folder}", "total_env_steps=60", *TRIAL, *extra],
        sweep_platform(),
    )


def test_pruned_trial_run_folder_says_pruned(tmp_path):
    from ampbench.sweeps.worker import run_worker

    # alpha starts at init_alpha: the second trial's is 4 orders of magnitude lower at every
    # logged step, so the median pruner (one startup trial) must stop it.
    cfg, folder, study = _prepare(
        tmp_path / "s",
        "sweep.n_trials=2",
        "sweep.n_startup_trials=1",
        "sweep.objective_metric=alpha",
        "sweep.objective_bounds=[0,1]",
        "sweep.pruner=median",
        "sweep.params.algo.init_alpha.low=1e-5",
    )
    base = {"algo.actor_lr": 1e-3, "algo.critic_lr": 1e-3, "algo.tau": 0.01, "algo.batch_size": 64}
    study.enqueue_trial({**base, "algo.init_alpha": 1.0})
    study.enqueue_trial({**base, "algo.init_alpha": 1e-4})
    assert run_worker(folder, 0, sweep_platform()) == 2
    first, second = study.get_trials()
    assert first.state == TrialState.COMPLETE and second.state == TrialState.PRUNED
    assert meta(second.user_attrs["run_dirs"][0])["status"] == "pruned"
    assert meta(first.user_attrs["run_dirs"][0])["status"] == "completed"


def test_crashed_trials_fail_with_their_error_and_the_study_goes_on(tmp_path):
    from ampbench.sweeps.worker import run_worker

    # a registered id that composes and validates, but whose discrete actions the learner refuses
    cfg, folder, study = _prepare(tmp_path / "s", "sweep.n_trials=2", "+sweep.params.env.id=[CartPole-v1]")
    assert run_worker(folder, 0, sweep_platform()) == 2
    for t in study.get_trials():
        assert (
            t.state == TrialState.FAIL and "only Box observation and action spaces" in t.user_attrs["error"]
        )
        assert meta(t.user_attrs["run_dirs"][0])["status"] == "failed"
        assert json.loads((Path(t.user_attrs["run_dirs"][0]) / "trial.json").read_text())["trial"] == t.number


def test_seeds_per_trial_runs_each_seed_and_averages(tmp_path):
    from ampbench.sweeps.worker import run_worker

    cfg, folder, study = _prepare(tmp_path / "s", "sweep.n_trials=1", "sweep.seeds_per_trial=2", "seed=5")
    assert run_worker(folder, 0, sweep_platform()) == 1
    (t,) = study.get_trials()
    assert t.state == TrialState.COMPLETE
    dirs = [Path(d) for d in t.user_attrs["run_dirs"]]
    assert [d.name for d in dirs] == ["trial_0_seed0", "trial_0_seed1"]
    assert [meta(d)["seed"] for d in dirs] == [5, 6] and all(meta(d)["status"] == "completed" for d in dirs)
    lo, hi = cfg.objective_bounds
    assert len(t.user_attrs["raw"]) == 2
    assert t.value == pytest.approx(sum((r - lo) / (hi - lo) for r in t.user_attrs["raw"]) / 2)
