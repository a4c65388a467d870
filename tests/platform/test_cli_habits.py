"""CLI habits users bring from Hydra and rl-zoo (issue 25): --cfg job, --dry-run, -m, next steps,
experiment names for report / eval / view / init_from, ls columns."""

import pytest

from ampbench.cli import main
from tests.conftest import PENDULUM_SAC

TINY = [o for o in PENDULUM_SAC if not o.startswith(("total_env_steps=", "log."))] + [
    "total_env_steps=40", "log.interval=20", "log.checkpoint_interval=20"]


@pytest.mark.parametrize("flags", [["--cfg", "job"], ["-m", "--cfg", "job"]])
def test_cfg_job_prints_the_composed_config_and_writes_nothing(tmp_path, monkeypatch, capsys, flags):
    monkeypatch.chdir(tmp_path)
    assert main(["run", *flags, *PENDULUM_SAC, "experiment=e", "seed=0,1", "algo.gamma=0.97"]) == 0
    out = capsys.readouterr().out
    assert "2 run(s) planned in runs/e" in out
    assert "# config of runs/e/seed=0" in out and "# config of runs/e/seed=1" in out
    assert "gamma: 0.97" in out and "id: Pendulum-v1" in out
    assert list(tmp_path.iterdir()) == []


def test_dry_run_lists_the_run_folders_options_anywhere(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", *PENDULUM_SAC, "experiment=e", "seed=0..2", "algo.tau=0.01,0.02", "--dry-run", "-m"]) == 0
    out = capsys.readouterr().out
    assert "6 run(s) planned in runs/e" in out and "# config" not in out
    for tau in ("0.01", "0.02"):
        for s in range(3):
            assert f"runs/e/algo.tau={tau},seed={s}" in out
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, needle", [
    (["--cfg", "hydra"], "--cfg hydra: only --cfg job"),
    (["--frobnicate"], "unknown option --frobnicate"),
])
def test_bad_run_options_are_one_line(tmp_path, monkeypatch, capsys, argv, needle):
    monkeypatch.chdir(tmp_path)
    assert main(["run", *PENDULUM_SAC, "experiment=e", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]
    assert list(tmp_path.iterdir()) == []


def test_a_finished_run_prints_the_next_steps(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", *TINY, "experiment=e"]) == 0
    out = capsys.readouterr().out
    assert "seed=0: completed" in out
    assert "next steps:" in out and "ampbench report runs/e " in out
    # eval / view record Go2 rollouts: not offered for a gym run
    assert "ampbench eval" not in out
