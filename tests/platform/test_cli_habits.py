"""CLI habits users bring from Hydra and rl-zoo: --cfg job, --dry-run, -m, next steps,
experiment names for report / eval / view / init_from, ls columns."""

import pytest

from ampbench.commands.cli import main
from tests.conftest import GO2_TINY_SAC_AMP, PENDULUM_SAC

TINY = [o for o in PENDULUM_SAC if not o.startswith(("total_env_steps=", "log."))] + [
    "total_env_steps=40",
    "log.interval=20",
    "log.checkpoint_interval=20",
]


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
    assert (
        main(["run", *PENDULUM_SAC, "experiment=e", "seed=0..2", "algo.tau=0.01,0.02", "--dry-run", "-m"])
        == 0
    )
    out = capsys.readouterr().out
    assert "6 run(s) planned in runs/e" in out and "# config" not in out
    for tau in ("0.01", "0.02"):
        for s in range(3):
            assert f"runs/e/algo.tau={tau},seed={s}" in out
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--cfg", "hydra"], "--cfg hydra: only --cfg job"),
        (["--frobnicate"], "unknown option --frobnicate"),
    ],
)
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


# A tiny but real AMP+SAC flat experiment of two seeds on the CPU (about 15 s), shared below.
GO2_TINY = [*GO2_TINY_SAC_AMP, "eval.schedule=[[0.5,0.3]]"]


@pytest.fixture(scope="module")
def go2_exp(tmp_path_factory):
    """runs/g/seed=0 and seed=1 under a fresh folder (in-process, so cwd is restored after)."""
    import os

    root = tmp_path_factory.mktemp("habits")
    old = os.getcwd()
    os.chdir(root)
    try:
        assert main(["run", *GO2_TINY, "experiment=g", "seed=0,1"]) == 0
    finally:
        os.chdir(old)
    return root


def test_eval_takes_an_experiment_name_and_evaluates_every_seed(go2_exp, monkeypatch, capsys):
    import numpy as np

    monkeypatch.chdir(go2_exp)
    for s in (0, 1):
        (go2_exp / f"runs/g/seed={s}/eval.npz").unlink(missing_ok=True)
    assert main(["eval", "g"]) == 0
    out = capsys.readouterr().out
    for s in (0, 1):
        assert f"wrote runs/g/seed={s}/eval.npz" in out
        assert len(np.load(go2_exp / f"runs/g/seed={s}/eval.npz")["time"]) == 10  # 0.3 s at 0.03 s
    assert main(["eval", "g", "--out", "x.npz"]) == 2
    assert "holds 2 runs" in capsys.readouterr().err and not (go2_exp / "x.npz").exists()


def test_a_run_name_as_ls_shows_it_resolves_under_runs_dir(go2_exp, tmp_path, monkeypatch):
    from ampbench.core.runstore import resolve_folder
    from ampbench.composition.warmstart import resolve_init_from

    monkeypatch.chdir(go2_exp)
    assert resolve_folder("g") == go2_exp.joinpath("runs/g").relative_to(go2_exp)
    assert resolve_folder("g/seed=1") == go2_exp.joinpath("runs/g/seed=1").relative_to(go2_exp)
    assert resolve_folder("nothing") == type(resolve_folder("g"))("nothing")  # unchanged: the caller names it
    assert str(resolve_init_from("g", 1)) == "runs/g/seed=1"
    monkeypatch.chdir(tmp_path)
    assert str(resolve_init_from("g", 0, go2_exp / "runs")) == str(go2_exp / "runs/g/seed=0")


def test_init_from_an_experiment_name(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", *TINY, "experiment=src"]) == 0
    assert main(["run", *TINY, "experiment=warm", "init_from=src"]) == 0
    import json

    meta = json.loads((tmp_path / "runs/warm/seed=0/meta.json").read_text())
    assert meta["init_from"] == "runs/src/seed=0"


@pytest.mark.parametrize("cmd", ["eval", "view"])
def test_eval_and_view_of_a_checkpoint_of_another_structure_is_one_line(
    go2_exp, tmp_path, monkeypatch, capsys, cmd
):
    import shutil

    import torch

    run = tmp_path / "runs/g/seed=0"
    shutil.copytree(go2_exp / "runs/g/seed=0", run)
    for f in ("eval.npz", "view.rrd"):
        (run / f).unlink(missing_ok=True)
    path = run / "checkpoints/last.pt"
    ckpt = torch.load(path, weights_only=False)
    first = next(iter(ckpt["learner"]["actor"]))
    ckpt["learner"]["actor"][first] = torch.zeros(3, 3)  # another network size
    torch.save(ckpt, path)
    monkeypatch.chdir(tmp_path)
    assert main([cmd, "g/seed=0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "runs/g/seed=0/checkpoints/last.pt does not fit" in err[0], err
    assert f"key 'actor.{first}' has shape [3, 3]" in err[0]
    assert not (run / "eval.npz").exists() and not (run / "view.rrd").exists()


def test_a_run_records_the_backend_it_used(go2_exp):
    import json

    run = go2_exp / "runs/g/seed=0"
    assert json.loads((run / "meta.json").read_text())["backend"] == "mujoco"
    assert (run / "config.yaml").read_text().startswith("# backend used: mujoco\n")


def _fake_run(folder, algo, terrain, rows):
    """A finished run folder as train writes it (meta.json, config.yaml, metrics.csv), no training."""
    import json

    folder.mkdir(parents=True)
    (folder / "meta.json").write_text(
        json.dumps({"status": "completed", "start_time": 0, "experiment": folder.parent.name})
    )
    (folder / "config.yaml").write_text(
        f"algo: {{name: {algo}}}\nenv: {{name: go2, id: ''}}\nterrain: {{name: {terrain}}}\n"
    )
    lines = ["step,env_steps,tracking_ratio,style_score"] + [",".join(map(str, r)) for r in rows]
    (folder / "metrics.csv").write_text("\n".join(lines) + "\n")


def test_ls_shows_algo_terrain_and_mean_std_of_last_scores_per_experiment(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    _fake_run(tmp_path / "runs/a/seed=0", "sac_amp", "wave", [(1, 8, 0.1, 0.9), (2, 16, 0.5, 0.3)])
    _fake_run(tmp_path / "runs/a/seed=1", "sac_amp", "wave", [(1, 8, 0.2, 0.4), (2, 16, 0.7, 0.5)])
    _fake_run(tmp_path / "runs/b/seed=0", "ppo_amp", "flat", [(1, 8, 0.25, 0.75)])
    assert main(["ls"]) == 0
    out = capsys.readouterr().out
    run_rows = [line for line in out.splitlines() if "seed=" in line]
    assert (
        "sac_amp" in run_rows[0]
        and "wave" in run_rows[0]
        and "ppo_amp" in run_rows[2]
        and "flat" in run_rows[2]
    )
    a = next(line for line in out.splitlines() if line.strip("│ ").startswith("a "))
    # last values 0.5, 0.7 -> mean 0.6, std (ddof 1) 0.1414; style 0.3, 0.5 -> 0.4 ± 0.1414
    assert "0.6 ± 0.14 (n=2)" in a and "0.4 ± 0.14 (n=2)" in a
    b = next(line for line in out.splitlines() if line.strip("│ ").startswith("b "))
    assert "0.25" in b and "0.75" in b and "±" not in b
