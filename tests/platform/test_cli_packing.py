"""`ampbench run ... run.max_parallel=N`: a multirun packed on this machine, one process per run."""

import json
import os

import pytest
import yaml


@pytest.mark.slow
def test_max_parallel_runs_two_at_once_each_in_its_own_process(cli, tmp_path, pendulum_sac):
    short = [a for a in pendulum_sac if not a.startswith(("total_env_steps", "algo.batch_size"))] + [
        "total_env_steps=100"
    ]
    out = cli(
        "run",
        *short,
        "experiment=p",
        "seed=0..1",
        "algo.batch_size=32,64",
        "run.max_parallel=2",
        cwd=tmp_path,
    ).stdout
    names = [f"algo.batch_size={b},seed={s}" for b in (32, 64) for s in (0, 1)]  # the Hydra path's names
    meta = {}
    for name in names:
        run = tmp_path / "runs/p" / name
        meta[name] = json.loads((run / "meta.json").read_text())
        assert meta[name]["status"] == "completed" and f"{name}: completed" in out
        cfg = yaml.safe_load((run / "config.yaml").read_text())
        assert f"algo.batch_size={cfg['algo']['batch_size']},seed={cfg['seed']}" == name
        assert (run / "console.log").is_file()
    pids = {m["pid"] for m in meta.values()}
    assert len(pids) == 4 and os.getpid() not in pids
    live, most = 0, 0  # the command's own account: a run's process started, or seen to have exited
    for line in out.splitlines():
        live += line.startswith("ampbench: start ") - (
            line.startswith("ampbench: ") and " ended (exit 0)" in line
        )
        most = max(most, live)
    assert most == 2 and live == 0  # two at once, never three
    first, second, *rest = sorted(meta.values(), key=lambda m: m["start_time"])
    for later in rest:  # two slots: a third run starts once one of the first two ended
        assert later["start_time"] >= min(first["end_time"], second["end_time"])


@pytest.mark.parametrize(
    "args, needle",
    [
        (["run.max_parallel=0"], "run.max_parallel=0: must be >= 1"),
        (["run.max_parallel=2", "launcher=joblib"], "launcher=joblib launches them itself"),
    ],
)
def test_bad_packing_is_one_line_and_exit_2(cli, tmp_path, pendulum_sac, args, needle):
    proc = cli("run", *pendulum_sac, "seed=0,1", *args, cwd=tmp_path, check=False)
    assert proc.returncode == 2 and needle in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "runs").exists()
