"""End-to-end `ampbench` CLI runs with tiny real settings on the CPU."""

import json
import os

import pytest
import torch
import yaml

from ampbench.core.runstore import read_metrics
from tests.conftest import sigkill_after_first_checkpoint


def test_help_explains_itself(cli, tmp_path):
    out = cli("--help", cwd=tmp_path).stdout
    for sub in ("run", "resume", "ls", "eval"):
        assert sub in out
    run_help = cli("run", "--help", cwd=tmp_path).stdout
    assert "seed=0..4" in run_help and "resume=true" in run_help


def test_run_leaves_a_complete_run_folder(cli, tmp_path, pendulum_sac):
    out = cli("run", *pendulum_sac, "experiment=e1", "seed=0..1", cwd=tmp_path).stdout
    assert "seed=0: completed" in out and "seed=1: completed" in out
    run = tmp_path / "runs" / "e1" / "seed=1"
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    assert cfg["seed"] == 1 and cfg["experiment"] == "e1" and cfg["algo"]["batch_size"] == 32
    meta = json.loads((run / "meta.json").read_text())
    assert meta["status"] == "completed" and meta["versions"]["torch"] and "git_commit" in meta
    assert meta["device"] == "cpu" and meta["end_time"] >= meta["start_time"]
    rows = read_metrics(run / "metrics.csv")
    assert [r["step"] for r in rows] == [20, 40, 60, 80, 100, 120, 140, 160, 180, 200]
    assert all(r["env_steps"] == 2 * r["step"] for r in rows)
    assert {"wall_time", "steps_per_s", "task_reward", "loss_qvalue", "alpha"} <= set(rows[-1])
    assert (run / "checkpoints" / "last.pt").exists()
    listing = cli("ls", "e1", cwd=tmp_path).stdout
    assert "seed=0" in listing and "seed=1" in listing and "completed" in listing


@pytest.mark.parametrize(
    "args, needle",
    [
        (["algo.batch_size=abc"], "abc"),
        (["algo.nosuchkey=3"], "nosuchkey"),
        (["algo=nosuch"], "algo/nosuch"),
        (["seed=5..1"], "5..1"),
        (["seed=a..b"], "a..b"),
        pytest.param(
            ["backend=mjwarp", "env=go2"],
            "CUDA",
            marks=pytest.mark.skipif(
                torch.cuda.is_available(), reason="the error is for machines without CUDA"
            ),
        ),
    ],
)
def test_bad_input_is_one_line_and_exit_2(cli, tmp_path, pendulum_sac, args, needle):
    proc = cli("run", *pendulum_sac, "experiment=bad", *args, cwd=tmp_path, check=False)
    assert proc.returncode == 2, proc.stderr
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ampbench: error:") and needle in err[0]
    assert not (tmp_path / "runs" / "bad").exists() or not any((tmp_path / "runs" / "bad").rglob("meta.json"))


def test_a_diverging_run_stops_with_its_reason(cli, tmp_path, pendulum_sac):
    """Absurd learning rates make every loss NaN by the first log: the run stops, diverged, saying why."""
    proc = cli(
        "run",
        *pendulum_sac,
        "experiment=div",
        "algo.critic_lr=1e30",
        "algo.actor_lr=1e30",
        cwd=tmp_path,
        check=False,
    )
    assert proc.returncode == 1 and "seed=0: diverged" in proc.stdout
    run = tmp_path / "runs" / "div" / "seed=0"
    meta = json.loads((run / "meta.json").read_text())
    assert meta["status"] == "diverged" and "training diverged at step 20" in meta["error"]
    assert "loss_qvalue = nan" in meta["error"]
    rows = read_metrics(run / "metrics.csv")
    assert [r["step"] for r in rows] == [20]  # the row that shows the blow-up is kept


def test_existing_run_needs_resume_and_resume_needs_a_run(cli, tmp_path, pendulum_sac):
    cli("run", *pendulum_sac, "experiment=e2", cwd=tmp_path)
    before = (tmp_path / "runs/e2/seed=0/metrics.csv").read_text()
    proc = cli("run", *pendulum_sac, "experiment=e2", cwd=tmp_path, check=False)
    assert proc.returncode == 2 and "exists" in proc.stderr and "resume=true" in proc.stderr
    assert (tmp_path / "runs/e2/seed=0/metrics.csv").read_text() == before
    proc = cli("resume", str(tmp_path / "runs/e2/nope"), cwd=tmp_path, check=False)
    assert proc.returncode == 2 and "nope" in proc.stderr
    ckpt = tmp_path / "runs/e2/seed=0/checkpoints/last.pt"
    ckpt.write_bytes(b"not a checkpoint")
    proc = cli("run", *pendulum_sac, "experiment=e2", "resume=true", cwd=tmp_path, check=False)
    assert proc.returncode == 2 and "corrupt checkpoint" in proc.stderr


def test_sigkill_then_resume_loses_and_duplicates_no_row(tmp_path, pendulum_sac, cli):
    args = [a for a in pendulum_sac if not a.startswith(("total_env_steps", "log."))]
    args += ["total_env_steps=1600", "log.interval=10", "log.checkpoint_interval=50", "experiment=k"]
    run = tmp_path / "runs/k/seed=0"
    sigkill_after_first_checkpoint(args, tmp_path, run)
    killed_rows = read_metrics(run / "metrics.csv")
    assert json.loads((run / "meta.json").read_text())["status"] == "running"
    assert 0 < len(killed_rows) < 80
    cli("resume", str(run), "--quiet", cwd=tmp_path)
    steps = [r["step"] for r in read_metrics(run / "metrics.csv")]
    assert steps == list(range(10, 801, 10))
    assert json.loads((run / "meta.json").read_text())["status"] == "completed"


def test_joblib_multirun_of_two_seeds(cli, tmp_path, pendulum_sac):
    short = [a for a in pendulum_sac if not a.startswith("total_env_steps")] + ["total_env_steps=100"]
    out = cli("run", *short, "experiment=j", "seed=0,1", "launcher=joblib", cwd=tmp_path).stdout
    assert "seed=0: completed" in out and "seed=1: completed" in out
    pids = {json.loads((tmp_path / f"runs/j/seed={s}/meta.json").read_text())["pid"] for s in (0, 1)}
    assert os.getpid() not in pids


def test_submitit_local_multirun(cli, tmp_path, pendulum_sac):
    short = [a for a in pendulum_sac if not a.startswith("total_env_steps")] + ["total_env_steps=100"]
    out = cli(
        "run",
        *short,
        "experiment=s",
        "seed=0,1",
        "launcher=slurm",
        "launcher.local_executor=true",
        cwd=tmp_path,
    ).stdout
    assert "seed=0: completed" in out and "seed=1: completed" in out
    assert (tmp_path / "runs/s/.submitit").is_dir()


def test_warm_start_from_an_experiment_takes_the_same_seed(cli, tmp_path, pendulum_sac):
    import torch

    cli("run", *pendulum_sac, "experiment=src", "seed=0..1", cwd=tmp_path)
    cli(
        "run",
        *pendulum_sac,
        "experiment=dst",
        "seed=0..1",
        "init_from=runs/src",
        "total_env_steps=40",
        "algo.warmup_steps=1000",
        cwd=tmp_path,
    )  # warm-up only: the actor is not updated
    for seed in (0, 1):
        meta = json.loads((tmp_path / f"runs/dst/seed={seed}/meta.json").read_text())
        assert meta["init_from"] == f"runs/src/seed={seed}" and meta["init_parts"] == "actor"
        src = torch.load(tmp_path / f"runs/src/seed={seed}/checkpoints/last.pt", weights_only=True)
        dst = torch.load(tmp_path / f"runs/dst/seed={seed}/checkpoints/last.pt", weights_only=True)
        for k, v in src["learner"]["actor"].items():
            assert torch.equal(v, dst["learner"]["actor"][k]), k
    proc = cli(
        "run", *pendulum_sac, "experiment=dst2", "seed=7", "init_from=runs/src", cwd=tmp_path, check=False
    )
    assert proc.returncode == 2 and "no run with seed 7" in proc.stderr


def test_periodic_evaluation_and_tensorboard(cli, tmp_path, pendulum_sac):
    cli(
        "run",
        *pendulum_sac,
        "experiment=ev",
        "eval.interval=100",
        "eval.episodes=2",
        "eval.max_steps=50",
        "log.tensorboard=true",
        cwd=tmp_path,
    )
    assert list((tmp_path / "runs/ev/seed=0/tensorboard").glob("events.out.tfevents.*"))
    rows = read_metrics(tmp_path / "runs/ev/seed=0/metrics.csv")
    evals = [r for r in rows if "eval_return" in r]
    assert [r["step"] for r in evals] == [100, 200]
    assert all(-50 * 16.3 <= r["eval_return"] <= 0 for r in evals)  # Pendulum: reward in [-16.3, 0] per step
