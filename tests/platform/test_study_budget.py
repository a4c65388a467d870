"""budget.seconds: a run ends `completed` (stopped_by budget) after a final checkpoint and
evaluation; the seconds are training time, counted across resumes."""

import json

import torch

from ampbench.core.runstore import read_metrics
from tests.conftest import sigkill_after_first_checkpoint


def _long(pendulum_sac, *extra):
    args = [a for a in pendulum_sac if not a.startswith("total_env_steps")]
    return [*args, "total_env_steps=10000000", *extra]


def test_time_budget_ends_the_run_completed_with_a_final_eval(cli, tmp_path, pendulum_sac):
    out = cli(
        "run",
        *_long(
            pendulum_sac,
            "budget.seconds=2",
            "eval.interval=10000000",
            "eval.episodes=1",
            "eval.max_steps=20",
            "experiment=b",
        ),
        cwd=tmp_path,
    ).stdout
    assert "seed=0: completed" in out
    run = tmp_path / "runs/b/seed=0"
    meta = json.loads((run / "meta.json").read_text())
    assert meta["status"] == "completed" and meta["stopped_by"] == "budget"
    assert "peak_gpu_memory_bytes" not in meta  # CPU: absent, not zero
    rows = read_metrics(run / "metrics.csv")
    assert rows[-1]["wall_time"] >= 2.0 and rows[-1]["env_steps"] < 10_000_000
    assert "eval_return" in rows[-1]  # the final evaluation, although eval.interval was never reached
    ckpt = torch.load(run / "checkpoints/last.pt", weights_only=True)
    assert ckpt["trainer"]["step"] == rows[-1]["step"]  # the final checkpoint is the last step


def test_steps_end_a_run_before_its_budget(cli, tmp_path, pendulum_sac):
    cli("run", *pendulum_sac, "budget.seconds=3600", "experiment=s", cwd=tmp_path)
    meta = json.loads((tmp_path / "runs/s/seed=0/meta.json").read_text())
    assert meta["status"] == "completed" and meta["stopped_by"] == "steps"


def test_budget_seconds_count_across_a_resume(cli, tmp_path, pendulum_sac):
    args = _long(
        pendulum_sac, "budget.seconds=6", "log.interval=10", "log.checkpoint_interval=50", "experiment=r"
    )
    run = tmp_path / "runs/r/seed=0"
    sigkill_after_first_checkpoint(args, tmp_path, run)
    saved = torch.load(run / "checkpoints/last.pt", weights_only=True)["trainer"]
    cli("resume", str(run), "--quiet", cwd=tmp_path)
    meta = json.loads((run / "meta.json").read_text())
    assert meta["status"] == "completed" and meta["stopped_by"] == "budget"
    rows = read_metrics(run / "metrics.csv")
    after = [r for r in rows if r["step"] > saved["step"]]
    # the resumed rows continue the checkpoint's clock: they do not start at 0 again
    assert after and after[0]["wall_time"] > saved["wall_time"] > 0
    assert rows[-1]["wall_time"] >= 6.0
    steps = [r["step"] for r in rows]
    assert steps == sorted(set(steps))  # no row doubled by the resume
