"""The worked extension examples of docs/extending.md (docs/examples/), run through ampbench itself."""

from __future__ import annotations

import importlib.util
import math

import pytest
import torch

from ampbench.composition import builders
from ampbench.composition.compose import compose_run
from ampbench.core.runstore import RunStore
from ampbench.composition.train import train_run
from tests.conftest import REPO

EXAMPLES = REPO / "docs" / "examples"
TD3_DIR = EXAMPLES / "td3_amp"
TD3_SEARCHPATH = f"hydra.searchpath=[file://{TD3_DIR}]"
GO2_TINY = [
    "env.num_envs=2",
    "algo.amp.batch_size=32",
    "algo.amp.expert_transitions=1000",
    "algo.amp.discriminator.hidden=[32,32]",
    "log.progress=false",
]


def _script():
    spec = importlib.util.spec_from_file_location("train_td3", TD3_DIR / "train_td3.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _td3():
    """Import docs/examples/td3_amp/td3_amp.py as the example's script does."""
    mod = _script().load_module()
    mod.register()
    return mod


pytestmark = pytest.mark.usefixtures("one_thread")  # conftest: tiny nets, one thread


@pytest.fixture
def td3_wired():
    """TD3 reachable from ampbench's builders as train_td3.py makes it: importing the module
    registers its schema and its learner (ampbench.core.plugins.register_learner)."""
    return _script().load_module()


def _pendulum(extra=()):
    return compose_run(
        [
            TD3_SEARCHPATH,
            "algo=td3_amp",
            "algo.amp.enabled=false",
            "env=gym",
            "env.id=Pendulum-v1",
            "env.num_envs=2",
            "algo.batch_size=128",
            "algo.warmup_steps=100",
            "algo.actor.hidden=[64,64]",
            "algo.critic.hidden=[64,64]",
            "log.progress=false",
            "experiment=td3",
            *extra,
        ]
    )


def test_td3_config_is_typed_by_its_schema():
    _td3()
    cfg = _pendulum()
    algo = builders.typed(cfg.algo)
    assert type(algo).__name__ == "TD3Config" and algo.policy_delay == 2 and algo.batch_size == 128
    with pytest.raises(Exception, match="policy_dely"):
        _pendulum(["algo.policy_dely=3"])


def _mean_return(env, policy, episodes: int = 4) -> float:
    from ampbench.composition.evaluate import mean_episode_return

    return mean_episode_return(env, policy, episodes, 200)


@pytest.mark.slow
def test_td3_learns_pendulum_through_the_builders_and_trainer(td3_wired, tmp_path):
    cfg = _pendulum(
        [
            "total_env_steps=7000",
            "algo.updates_per_step=2",
            "log.interval=250",
            "log.checkpoint_interval=1000",
            f"runs_dir={tmp_path}",
        ]
    )
    torch.manual_seed(0)
    eval_env = builders.build_env(cfg, torch.device("cpu"), n=4, seed=123)
    before = _mean_return(eval_env, builders.build_run(cfg).learner.policy())
    run_dir = tmp_path / "td3" / "seed=0"
    train_run(cfg, run_dir)
    store = RunStore(run_dir)
    assert store.meta()["status"] == "completed"
    rows = store.metrics()
    assert [r["step"] for r in rows][-1] == 3500 and len(rows) == 14
    assert all(math.isfinite(rows[-1][k]) for k in ("loss_qvalue", "loss_actor", "task_reward"))
    state = store.load_checkpoint()  # weights_only=True
    learner = builders.build_run(cfg).learner
    learner.load_state_dict(state["learner"])
    after = _mean_return(eval_env, learner.policy())
    # An untrained policy scores about -1200 to -1500 per 200-step episode; after 7000
    # transitions (two updates each) TD3 swings the pendulum up from most starts.
    assert after > before + 300 and after > -600, (before, after)


def test_the_script_trains_one_run(tmp_path, monkeypatch):
    """train_td3.py's own entry point, as the docs show it (Pendulum, tiny)."""
    script = _script()
    monkeypatch.chdir(tmp_path)
    assert (
        script.main(
            [
                "env=gym",
                "env.id=Pendulum-v1",
                "algo.amp.enabled=false",
                "env.num_envs=2",
                "algo.batch_size=32",
                "algo.warmup_steps=10",
                "total_env_steps=100",
                "log.interval=10",
                "experiment=td3s",
                "log.progress=false",
            ]
        )
        == 0
    )
    meta = RunStore(tmp_path / "runs/td3s/seed=0").meta()
    assert meta["status"] == "completed" and "algo=td3_amp" in meta["overrides"]


def test_td3_checkpoint_resumes_without_losing_rows(td3_wired, tmp_path):
    cfg = _pendulum(
        [
            "total_env_steps=400",
            "log.interval=20",
            "log.checkpoint_interval=40",
            f"runs_dir={tmp_path}",
            "algo.warmup_steps=20",
        ]
    )
    run_dir = tmp_path / "td3" / "seed=0"
    train_run(cfg, run_dir)
    first = RunStore(run_dir).metrics()
    more = _pendulum(
        [
            "total_env_steps=600",
            "log.interval=20",
            "log.checkpoint_interval=40",
            f"runs_dir={tmp_path}",
            "algo.warmup_steps=20",
            "resume=true",
        ]
    )
    train_run(more, run_dir)
    rows = RunStore(run_dir).metrics()
    assert [r["step"] for r in rows] == list(range(20, 301, 20))
    assert rows[: len(first)] == first


def test_td3_with_amp_on_the_go2(td3_wired, tmp_path):
    cfg = compose_run(
        [
            TD3_SEARCHPATH,
            "algo=td3_amp",
            "scale=cpu",
            "algo.batch_size=32",
            "algo.warmup_steps=4",
            "algo.capacity=1000",
            "algo.actor.hidden=[32,32]",
            "algo.critic.hidden=[32,32]",
            "total_env_steps=48",
            "log.interval=8",
            "log.checkpoint_interval=16",
            f"runs_dir={tmp_path}",
            "experiment=td3_go2",
            *GO2_TINY,
        ]
    )
    run_dir = tmp_path / "td3_go2" / "seed=0"
    train_run(cfg, run_dir)
    rows = RunStore(run_dir).metrics()
    assert RunStore(run_dir).meta()["status"] == "completed" and rows[-1]["step"] == 24
    last = rows[-1]
    for key in ("disc_reward", "loss_amp", "loss_grad", "d_expert", "d_policy", "loss_qvalue"):
        assert math.isfinite(last[key]), key
    assert 0.0 <= last["disc_reward"] <= 2.0  # reward_coef * a score in [0, 1]


def test_td3_runs_from_the_cli_through_the_registration_hook(cli, tmp_path, monkeypatch):
    """`ampbench run` with a learner registered from a plugin module (the hook the docs ask for)."""
    monkeypatch.setenv("AMPBENCH_PLUGINS", str(TD3_DIR / "td3_amp.py"))
    cli(
        "run",
        TD3_SEARCHPATH,
        "algo=td3_amp",
        "algo.amp.enabled=false",
        "env=gym",
        "env.id=Pendulum-v1",
        "env.num_envs=2",
        "algo.batch_size=32",
        "algo.warmup_steps=10",
        "total_env_steps=200",
        "log.interval=20",
        "experiment=td3cli",
        "--quiet",
        cwd=tmp_path,
    )
    assert RunStore(tmp_path / "runs/td3cli/seed=0").meta()["status"] == "completed"


# --- a new robot: a gymnasium task on our own MJCF ------------------------------------------
def test_sprawl_robot_is_a_batched_env_for_the_learners(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLES / "robot"))
    cfg = compose_run(["env=gym", "env.id=sprawl:Sprawl-v0", "algo=sac", "env.num_envs=2"])
    env = builders.build_env(cfg, torch.device("cpu"))
    td = env.reset()
    assert td["observation"].shape == (2, 27) and td["observation"].dtype == torch.float32
    assert env.action_spec.shape[-1] == 8
    td = env.rand_step(td)
    assert td["next", "reward"].shape == (2, 1)


def test_sprawl_robot_trains_from_the_cli(cli, tmp_path, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", str(EXAMPLES / "robot"))
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    cli(
        "run",
        "env=gym",
        "env.id=sprawl:Sprawl-v0",
        "algo=ppo",
        "env.num_envs=2",
        "algo.num_steps=16",
        "algo.actor.hidden=[32,32]",
        "algo.critic.hidden=[32,32]",
        "total_env_steps=128",
        "log.interval=16",
        "experiment=sprawl",
        "--quiet",
        cwd=tmp_path,
    )
    store = RunStore(tmp_path / "runs/sprawl/seed=0")
    assert store.meta()["status"] == "completed"
    assert {"loss_objective", "task_reward"} <= set(store.metrics()[-1])


# --- a new sweep space -----------------------------------------------------------------------
def test_new_sweep_space_runs_as_a_sweep_config(tmp_path, monkeypatch):
    """The example yaml placed in (a copy of) platform/config/sweep/ is a working sweep."""
    import shutil

    import optuna

    from ampbench.sweeps import compose as sweep_compose
    from ampbench.commands.cmd_sweep import sweep_platform
    from ampbench.sweeps.runner import run_sweep

    config = tmp_path / "config"
    shutil.copytree(sweep_compose.config_dir(), config)
    shutil.copy(EXAMPLES / "sweeps" / "pendulum_discount.yaml", config / "sweep")
    monkeypatch.setattr(sweep_compose, "config_dir", lambda: config)
    monkeypatch.chdir(tmp_path)
    status = run_sweep(
        [
            "sweep=pendulum_discount",
            "workers=1",
            "sweep.n_trials=2",
            "env.num_envs=2",
            "algo.batch_size=32",
            "algo.warmup_steps=10",
            "algo.actor.hidden=[32,32]",
            "algo.critic.hidden=[32,32]",
            "total_env_steps=200",
            "log.interval=20",
            "log.progress=false",
        ],
        sweep_platform(),
    )
    assert status == 0
    folder = tmp_path / "runs" / "sweeps" / "pendulum_discount"
    study = optuna.load_study(study_name="pendulum_discount", storage=f"sqlite:///{folder / 'study.db'}")
    trials = study.get_trials()
    assert len(trials) == 2 and all(t.state.name == "COMPLETE" for t in trials)
    for t in trials:
        assert 0.9 <= t.params["algo.gamma"] <= 0.999 and t.params["replay"] in ("uniform", "prioritized")
        assert 0.0 <= t.value <= 1.0
    assert (folder / "sensitivity.md").is_file()


# --- a new report section --------------------------------------------------------------------
def test_episode_length_section_is_added_to_the_report(cli, tmp_path, monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    spec = importlib.util.spec_from_file_location(
        "episode_length", EXAMPLES / "report_section" / "episode_length.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    cli(
        "run",
        "env=gym",
        "env.id=Pendulum-v1",
        "algo=sac",
        "env.num_envs=2",
        "algo.batch_size=32,64",
        "algo.warmup_steps=10",
        "algo.updates_per_step=1",
        "algo.actor.hidden=[32,32]",
        "algo.critic.hidden=[32,32]",
        "seed=0..1",
        "total_env_steps=1000",
        "log.interval=50",
        "experiment=e",
        "--quiet",
        cwd=tmp_path,
    )
    out = tmp_path / "report"
    cli("report", str(tmp_path / "runs/e"), "--out", str(out), "--no-snapshots", cwd=tmp_path)
    before = (out / "report.md").read_text()
    mod.add_to_report([tmp_path / "runs/e"], out)
    text = (out / "report.md").read_text()
    assert text.startswith(before.rstrip("\n")) and "## Episode length" in text
    section = text.split("## Episode length", 1)[1]
    rows = [ln for ln in section.splitlines() if ln.startswith("| ") and "batch_size" in ln]
    assert len(rows) == 2 and all("| 2 |" in r for r in rows), rows  # two groups of two seeds
    assert all("| 200.0 | 0.0 |" in r for r in rows)  # Pendulum's episodes always last 200 steps
    assert (out / "figures" / "episode_length.png").stat().st_size > 1000


def test_td3_actor_warm_start_into_wider_inputs(td3_wired):
    """parts="actor" copies the actor into a wider first layer, the new inputs at zero weight."""
    from ampbench.algorithms.config import MLPConfig
    from ampbench.algorithms.networks import build_mlp

    small = build_mlp(3, 1, MLPConfig(hidden=[8], activation="relu"))
    cfg = _pendulum()
    learner = td3_wired.TD3Learner(builders.build_env(cfg, torch.device("cpu")), builders.typed(cfg.algo))
    wide = build_mlp(5, 1, MLPConfig(hidden=[8], activation="relu"))
    learner.actor = torch.nn.Sequential(wide, torch.nn.Tanh())
    learner.actor_target = torch.nn.Sequential(
        build_mlp(5, 1, MLPConfig(hidden=[8], activation="relu")), torch.nn.Tanh()
    )
    state = {"actor": torch.nn.Sequential(small, torch.nn.Tanh()).state_dict()}
    learner.load_state_dict(state, parts="actor")
    w = learner.actor[0][0].weight
    assert torch.equal(w[:, :3], small[0].weight) and torch.all(w[:, 3:] == 0)
    assert torch.equal(learner.actor_target[0][0].weight, w)


# --- a new terrain option --------------------------------------------------------------------
def test_wave_5cm_terrain_builds_a_go2_env_with_its_levels():
    cfg = compose_run(
        [
            f"hydra.searchpath=[file://{EXAMPLES / 'terrain'}]",
            "terrain=wave_5cm",
            "scale=cpu",
            "env.num_envs=2",
        ]
    )
    assert cfg.terrain.name == "wave" and cfg.terrain.levels == 8 and cfg.terrain.max_height == 0.05
    assert cfg.terrain.curriculum and cfg.terrain.in_observation  # inherited from terrain=wave
    device = torch.device("cpu")
    env = builders.build_env(cfg, device, builders.build_motion_library(cfg, device))
    wave = env.terrain
    assert wave.levels == 8 and math.isclose(float(wave.amplitudes.max()), 0.025, rel_tol=1e-6)
    heights, _size = wave.heightfield()
    assert (
        0.0 <= heights.min() and heights.max() <= 0.05 + 1e-6
    )  # A (1 + (sin + sin) / 2) <= 2 A = max_height
    td = env.rand_step(env.reset())
    assert td["next", "observation"].shape[0] == 2
