"""`ampbench export --slim`: a few-MB copy of runs that report, eval and init_from accept."""

import json

import pytest
import torch

GO2_TINY = [
    "scale=cpu",
    "backend=mujoco",
    "algo=sac_amp",
    "env.num_envs=2",
    "algo.batch_size=32",
    "algo.warmup_steps=4",
    "algo.updates_per_step=1",
    "replay.capacity=1000",
    "algo.actor.hidden=[32,32]",
    "algo.critic.hidden=[32,32]",
    "algo.amp.batch_size=32",
    "algo.amp.discriminator.hidden=[32,32]",
    "algo.amp.expert_transitions=1000",
    "total_env_steps=48",
    "log.interval=8",
    "log.checkpoint_interval=16",
    "eval.seconds_per_command=0.5",
    "--quiet",
]


def _report_body(path):
    # the first lines name the folders and the time it was generated: the rest must be equal
    return [ln for ln in path.read_text().splitlines() if not ln.startswith("Generated ")]


@pytest.mark.slow
def test_slim_export_round_trip(cli, tmp_path):
    cli("run", *GO2_TINY, "experiment=src", "seed=0..1", cwd=tmp_path)
    for seed in (0, 1):
        cli("eval", f"runs/src/seed={seed}", cwd=tmp_path)
    # exported under the same folder name, so that the run names in the reports are equal
    out = cli("export", "runs/src", "--slim", "slim/src", cwd=tmp_path).stdout
    assert "exported 2 run(s)" in out
    run, slim = tmp_path / "runs/src/seed=0", tmp_path / "slim/src/seed=0"
    full = torch.load(run / "checkpoints/last.pt", weights_only=True)
    small = torch.load(slim / "checkpoints/last.pt", weights_only=True)
    assert set(small["learner"]) == {"actor", "norm", "amp", "step"} and "replay" in full["learner"]
    assert (slim / "eval.npz").read_bytes() == (run / "eval.npz").read_bytes()
    assert json.loads((slim / "meta.json").read_text())["slim_export_of"] == "runs/src/seed=0"
    # the report from the exports equals the report from the runs
    cli("report", "runs/src", "--out", "rep_runs", "--no-snapshots", "--grid-step", "8", cwd=tmp_path)
    cli("report", "slim/src", "--out", "rep_slim", "--no-snapshots", "--grid-step", "8", cwd=tmp_path)
    assert _report_body(tmp_path / "rep_runs/report.md") == _report_body(tmp_path / "rep_slim/report.md")
    # eval reads an export
    cli("eval", "slim/src/seed=1", "--out", "slim_eval.npz", cwd=tmp_path)
    assert (tmp_path / "slim_eval.npz").is_file()
    # init_from an export gives the actor init_from the run gives (warm-up only: no actor update)
    warm = ["total_env_steps=8", "algo.warmup_steps=1000", "seed=0"]
    cli("run", *GO2_TINY, *warm, "experiment=from_run", "init_from=runs/src", cwd=tmp_path)
    cli("run", *GO2_TINY, *warm, "experiment=from_slim", "init_from=slim/src", cwd=tmp_path)
    a = torch.load(tmp_path / "runs/from_run/seed=0/checkpoints/last.pt", weights_only=True)["learner"]
    b = torch.load(tmp_path / "runs/from_slim/seed=0/checkpoints/last.pt", weights_only=True)["learner"]
    for part in ("actor", "norm"):
        for k, v in a[part].items():
            assert torch.equal(v, b[part][k]), (part, k)
    # bad input: one line, nothing written
    proc = cli("export", "runs/src", "--slim", "slim/src", cwd=tmp_path, check=False)
    assert proc.returncode == 2 and "exists" in proc.stderr
    proc = cli("export", "nowhere", "--slim", "x", cwd=tmp_path, check=False)
    assert proc.returncode == 2 and "nowhere" in proc.stderr and not (tmp_path / "x").exists()
