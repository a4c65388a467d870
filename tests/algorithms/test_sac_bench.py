"""bench_learner and bench_replay produce consistent numbers on a small CPU setup."""

import pytest
from torchrl.envs import Compose, RewardSum, StepCounter, TransformedEnv

from ampbench.algorithms.bench import bench_learner, bench_replay, compare_prioritized
from ampbench.algorithms.config import MLPConfig, ReplayConfig, SACConfig
from ampbench.algorithms.sac import SACLearner
from ampbench.envs.config import EnvConfig
from ampbench.envs.gym_env import make_gym_env


def test_bench_learner_phases():
    env = TransformedEnv(make_gym_env(EnvConfig(name="gym", id="Pendulum-v1"), 4, "cpu", 0),
                         Compose(RewardSum(), StepCounter()))
    cfg = SACConfig(actor=MLPConfig(hidden=[32]), critic=MLPConfig(hidden=[32]), batch_size=64,
                    warmup_steps=5, updates_per_step=2)
    learner = SACLearner(env, cfg, ReplayConfig(capacity=1000), None, seed=0)
    out = bench_learner(learner, seconds=2.0)
    assert out["device"] == "cpu" and out["num_envs"] == 4 and out["iterations"] > 0
    assert out["env_steps_per_s"] == pytest.approx(out["iterations"] * 4 / out["seconds"])
    # two updates per vectorised step after warm-up
    assert out["updates_per_s"] == pytest.approx(2 * out["iterations"] / out["seconds"], rel=1e-6)
    assert set(out["phase_share"]) == {"collect", "sample", "update"}
    assert sum(out["phase_share"].values()) == pytest.approx(1.0)
    assert out["update_ms"] > 0 and out["sample_ms"] > 0


def test_bench_replay_samplers():
    rows = compare_prioritized(capacity=2048, batch_size=256, device="cpu", seconds=0.3)
    assert [r["kind"] for r in rows] == ["uniform", "prioritized", "prioritized"]
    assert [r["sampler"] for r in rows] == ["", "torch", "torchrl"]
    assert rows[0]["update_priority_ms"] == 0 and all(r["update_priority_ms"] > 0 for r in rows[1:])
    one = bench_replay(ReplayConfig(kind="recent", capacity=1000, recent_capacity=100), 64, "cpu", 0.1)
    assert one["batches"] >= 3 and one["sample_ms"] > 0
