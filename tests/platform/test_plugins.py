"""The learner registry (ampbench.core.plugins): built-in learners and plugins' learners in one place."""

from __future__ import annotations

import importlib
import sys
from dataclasses import dataclass, field

import pytest
import torch
from omegaconf import OmegaConf

from ampbench.composition import builders

from ampbench.core import plugins
from ampbench.algorithms.config import AMPConfig, PPOConfig, ReplayConfig, SACConfig
from ampbench.composition.compose import compose_run
from ampbench.core.errors import UserError

pytestmark = pytest.mark.usefixtures("one_thread")  # conftest: tiny nets, one thread


@dataclass
class _ToyConfig:
    name: str = "toy"
    amp: AMPConfig = field(default_factory=AMPConfig)


@pytest.fixture
def restore_registry():
    before = dict(plugins._LEARNERS)
    yield
    plugins._LEARNERS.clear()
    plugins._LEARNERS.update(before)


def _cfg(algo, **groups):
    return OmegaConf.create(
        {
            "algo": OmegaConf.structured(algo),
            "seed": 7,
            **{k: OmegaConf.structured(v) for k, v in groups.items()},
        }
    )


def test_builtin_learners_are_entries_of_the_same_registry():
    for module in builders.BUILTIN_LEARNERS:  # what build_learner imports first
        importlib.import_module(module)
    sac, ppo = plugins.registered_learner(SACConfig), plugins.registered_learner(PPOConfig)
    assert sac is not None and sac.groups == ("replay",)
    assert ppo is not None and ppo.groups == ()
    assert builders.register_learner is plugins.register_learner  # the name the docs use


def test_a_registered_factory_gets_env_config_amp_seed_and_its_groups(restore_registry):
    got = {}

    def factory(env, algo, amp, seed, replay):
        got.update(env=env, algo=algo, amp=amp, seed=seed, replay=replay)
        return "learner"

    plugins.register_learner(_ToyConfig, factory, groups=("replay",))
    cfg = _cfg(_ToyConfig(name="t"), replay=ReplayConfig(capacity=123))
    assert builders.build_learner(cfg, "env", "amp") == "learner"
    assert got["env"] == "env" and got["amp"] == "amp" and got["seed"] == 7
    assert isinstance(got["algo"], _ToyConfig) and got["algo"].name == "t"
    assert isinstance(got["replay"], ReplayConfig) and got["replay"].capacity == 123


def test_a_later_registration_replaces_the_earlier(restore_registry):
    plugins.register_learner(_ToyConfig, lambda env, algo, amp, seed: "first")
    plugins.register_learner(_ToyConfig, lambda env, algo, amp, seed: "second")
    assert builders.build_learner(_cfg(_ToyConfig()), None, None) == "second"


def test_an_unregistered_schema_is_a_user_error_naming_it(restore_registry):
    plugins._LEARNERS.pop(_ToyConfig, None)
    with pytest.raises(UserError, match=r"algo=toy: no learner for schema _ToyConfig"):
        builders.build_learner(_cfg(_ToyConfig()), None, None)


@pytest.mark.parametrize("algo, kind", [("sac", "SACLearner"), ("ppo", "PPOLearner")])
def test_builtin_algos_build_through_the_registry(algo, kind):
    cfg = compose_run(
        [
            f"algo={algo}",
            "env=gym",
            "env.id=Pendulum-v1",
            "env.num_envs=2",
            "replay.capacity=321",
            "algo.actor.hidden=[8]",
            "algo.critic.hidden=[8]",
        ]
    )
    env = builders.build_env(cfg, torch.device("cpu"))
    learner = builders.build_learner(cfg, env, None)
    assert type(learner).__name__ == kind and learner.num_envs == 2
    if algo == "sac":  # SAC's entry names the replay group: the learner got the composed one
        assert learner.replay.cfg.capacity == 321


def test_a_plugin_file_registers_its_learner(tmp_path, monkeypatch, restore_registry):
    plugin = tmp_path / "toy_plugin.py"
    plugin.write_text(
        "from ampbench.core.plugins import register_learner\n"
        "class ToySchema: pass\n"
        "register_learner(ToySchema, lambda env, algo, amp, seed: ('toy', seed))\n"
    )
    monkeypatch.setenv("AMPBENCH_PLUGINS", str(plugin))
    plugins.load_plugins()
    module = sys.modules["ampbench_plugin_toy_plugin"]
    assert plugins.registered_learner(module.ToySchema).factory(None, None, None, 3) == ("toy", 3)


def test_a_missing_plugin_file_is_a_user_error(monkeypatch):
    monkeypatch.setenv("AMPBENCH_PLUGINS", "/no/such/plugin.py")
    with pytest.raises(UserError, match="no such file /no/such/plugin.py"):
        plugins.load_plugins()
