"""Bad input to `ampbench run` / `resume` / `unlock`: exit 2, one line naming the value, nothing written.

In-process (``ampbench.commands.cli.main``): these fail while composing, before anything trains.
"""

import json

import pytest
import torch

from ampbench.commands.cli import main
from tests.conftest import PENDULUM_SAC

GO2 = ["backend=mujoco", "total_env_steps=8"]


@pytest.mark.parametrize(
    "args, needle",
    [
        (["env.num_envs=0"], "env.num_envs=0: must be >= 1"),
        (["algo.batch_size=0"], "algo.batch_size=0: must be >= 1"),
        (["algo.gamma=5"], "algo.gamma=5.0: must be in (0, 1]"),
        (["algo.actor.hidden=[-4]"], "algo.actor.hidden=[-4]: hidden sizes must be positive"),
        (["algo.critic.hidden=[]"], "algo.critic.hidden=[]"),
        (["env.id=Pendulum-v9"], "env.id=Pendulum-v9"),
        (["env.id=NoSuchEnv-v0"], "env.id=NoSuchEnv-v0"),
        (["algo.actor.activation=sigmoidish"], "unknown activation; choose one of elu, gelu"),
        (["replay.kind=fifo"], "replay.kind=fifo: choose one of uniform, prioritized, recent"),
        (["replay.capacity=0"], "replay.capacity=0: must be >= 1"),
        (["backend.device=tpu"], "backend.device=tpu: choose auto, cpu, cuda or cuda:N"),
        pytest.param(
            ["backend.device=cuda:0"],
            "backend.device=cuda:0: CUDA is not available",
            marks=pytest.mark.skipif(
                torch.cuda.is_available(), reason="the error is for machines without CUDA"
            ),
        ),
        (["total_env_steps=0"], "total_env_steps=0: must be >= 1"),
        (["total_env_steps=-5"], "total_env_steps=-5: must be >= 1"),
        (["log.interval=0"], "log.interval=0: must be >= 1"),
        (["log.checkpoint_interval=-1"], "log.checkpoint_interval=-1: must be >= 0"),
        (["eval.interval=-3"], "eval.interval=-3: must be >= 0"),
        (["eval.episodes=0"], "eval.episodes=0: must be >= 1"),
        (["algo.actor_lr=0"], "algo.actor_lr=0.0: must be a positive number"),
        (["seed=-1"], "seed=-1: must be >= 0"),
        (["init_parts=critic"], "init_parts=critic: choose one of actor, all"),
        (["seed=0..5000"], "makes 5001 runs, more than run.max_jobs=1000"),
        (["seed=0..20", "run.max_jobs=10"], "more than run.max_jobs=10"),
        (["seed=5..1"], "start 5 is greater than end 1"),
        (["seed=a..b"], "bad range 'seed=a..b'"),
        (["experiment=../outside"], "experiment=../outside: must be a name inside runs_dir"),
        (["experiment=/tmp/abs"], "experiment=/tmp/abs: must be a name inside runs_dir"),
        (["experiment=${oc.env:HOME}"], "interpolations"),
        (["init_from=../runs/a"], "init_from=../runs/a: no such run or experiment folder"),
        (["init_from=runs/src/seed=0"], "init_from=runs/src/seed=0: no such run"),
        (["algo.batch_size=[1,2"], "quote values"),
        (["algo=sac_ampp"], "choose one of ppo, ppo_amp, sac, sac_amp (did you mean algo=sac_amp?)"),
        (["algo.batch_sise=3"], "algo.batch_sise: no such config key (did you mean algo.batch_size?)"),
        (["+algo.extra=3"], "algo.extra: no such config key in SACConfig"),
    ],
)
def test_bad_run_input_is_one_line_exit_2_nothing_written(tmp_path, monkeypatch, capsys, args, needle):
    monkeypatch.chdir(tmp_path)
    code = main(["run", *PENDULUM_SAC, "experiment=bad", *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("ampbench: error:"), err
    assert needle in err[0]
    assert not (tmp_path / "runs").exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "args, needle",
    [
        (["motion.clips=[no_such_clip]", "motion.weights=[1.0]"], "no motion clip 'no_such_clip'"),
        (["env.num_envs=0"], "env.num_envs=0"),
    ],
)
def test_bad_go2_input_is_refused_before_the_folder(tmp_path, monkeypatch, capsys, args, needle):
    monkeypatch.chdir(tmp_path)
    code = main(["run", *GO2, "experiment=bad", *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and needle in err[0], err
    assert list(tmp_path.iterdir()) == []


def test_a_path_with_dots_or_equals_is_a_path_not_a_range(tmp_path, monkeypatch):
    from ampbench.composition.compose import expand_ranges

    assert expand_ranges(["seed=0..2"]) == ["seed=0,1,2"]
    assert expand_ranges(["experiment=a..b/c"]) == ["experiment=a..b/c"]
    assert expand_ranges(["init_from=../runs/a"]) == ["init_from=../runs/a"]
    assert expand_ranges(["init_from=runs/a/seed=0"]) == ["init_from='runs/a/seed=0'"]


@pytest.mark.parametrize(
    "argv, code, needle",
    [
        (["resume", "runs/none/seed=0"], 2, "no run there"),
        (["unlock", "runs/none"], 2, "no run folder runs/none"),
    ],
)
def test_resume_and_unlock_of_nothing(tmp_path, monkeypatch, capsys, argv, code, needle):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == code
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]
    assert list(tmp_path.iterdir()) == []


def test_resume_of_a_run_with_a_corrupt_meta_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    run = tmp_path / "runs/e/seed=0"
    run.mkdir(parents=True)
    (run / "meta.json").write_text("{not json")
    assert main(["resume", str(run)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "corrupt meta.json" in err[0]
    assert sorted(p.name for p in run.iterdir()) == ["meta.json"]
    assert (run / "meta.json").read_text() == "{not json"
    json.dumps(err)  # plain text


def test_ls_skips_a_corrupt_meta_and_flags_a_dead_running_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    for name, text in (("bad", "{x"), ("dead", json.dumps({"status": "running", "start_time": 0}))):
        (tmp_path / f"runs/e/{name}").mkdir(parents=True)
        (tmp_path / f"runs/e/{name}/meta.json").write_text(text)
    assert main(["ls"]) == 0
    out = capsys.readouterr()
    assert "skipped runs/e/bad: corrupt meta.json" in out.err and "Traceback" not in out.err
    assert "dead" in out.out and "no live writer" in out.out


@pytest.mark.parametrize(
    "target, needle",
    [
        ("sqlite:///nowhere/typo.db", "no database file nowhere/typo.db"),
        ("journal:nowhere.log", "no journal file nowhere.log"),
        ("sweepdir", "corrupt sweepdir/sweep.yaml: ParserError"),
    ],
)
def test_dashboard_bad_targets_are_one_line(tmp_path, monkeypatch, capsys, target, needle):
    pytest.importorskip("optuna_dashboard")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sweepdir").mkdir()
    (tmp_path / "sweepdir/sweep.yaml").write_text("sweep: [")
    assert main(["dashboard", target]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sweepdir"]


def test_report_md_shows_html_in_config_values_as_text(tmp_path):
    from ampbench.analysis.report_render import write_markdown

    ctx = {
        "title": "r",
        "generated": "now",
        "folders": ["runs/<b>x</b>"],
        "notes": ["<img src=x onerror=alert(1)>"],
        "summary": "",
        "runs": [],
        "sweeps": [],
    }
    text = write_markdown(ctx, tmp_path / "report.md").read_text()
    assert "&lt;img src=x onerror=alert(1)&gt;" in text and "runs/&lt;b&gt;x&lt;/b&gt;" in text
    assert "<img" not in text and "<b>" not in text
