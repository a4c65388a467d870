"""backend.compile: the task code ahead-of-time compiled gives the eager env's transitions."""

import dataclasses
from types import SimpleNamespace

import pytest
import torch

from ampbench.core.cpu_aot import AotFunction
from ampbench.envs.config import BackendConfig, EnvConfig, TerrainConfig
from ampbench.envs.errors import NonFiniteActionError
from ampbench.envs.go2 import robot
from ampbench.envs.go2_env import Go2Env
from ampbench.envs.motions.library import MotionLibrary

WAVE = TerrainConfig(name="wave", in_observation=True, tile_size=4.0)


@pytest.fixture(scope="module")
def walk_trot():
    return MotionLibrary.from_names(["walk", "trot"], [1.0, 1.0], "cpu", robot.CONTROL_DT)


@pytest.mark.parametrize("reset_from", ["motion", "noise"])
def test_compiled_env_matches_eager_through_steps_and_resets(reset_from, walk_trot):
    """Same seed, same actions: observations, AMP features, rewards and done flags agree step by step.

    The wave terrain runs every compiled part (plane placement, post-step task code, the reset's
    writes and readout, and from the motion library its start states); short episodes and random
    targets make worlds fall and reset on the way, a few worlds at a time.
    """
    lib = walk_trot if reset_from == "motion" else None
    envs = [
        Go2Env(
            EnvConfig(max_episode_steps=8),
            WAVE,
            BackendConfig(name="mujoco", threads=1, compile=c),
            4,
            motion_lib=lib,
        )
        for c in (False, True)
    ]
    tds = [env.reset() for env in envs]
    actions = torch.rand(20, 4, 12, generator=torch.Generator().manual_seed(3)) * 2 - 1
    resets, kept = 0, []
    for i, a in enumerate(actions):
        outs = []
        for k, env in enumerate(envs):
            tds[k]["action"] = a.clone()
            full, tds[k] = env.step_and_maybe_reset(tds[k])
            outs.append(full["next"])
        eager, compiled = outs
        kept.append((compiled, compiled.clone(), tds[1], tds[1].clone()))
        for key in ("observation", "amp_obs", "reward", "tracking_ratio"):
            torch.testing.assert_close(compiled[key], eager[key], atol=1e-4, rtol=1e-4, msg=key)
        assert torch.equal(compiled["done"], eager["done"])
        for key in ("observation", "amp_obs", "episode_reward", "step_count", "done"):
            torch.testing.assert_close(tds[1][key], tds[0][key], atol=1e-4, rtol=1e-4, msg=key)
        # the next root's tables are its own, as step_mdp's: not the step record's
        assert tds[1]["reward_terms"] is not full["next", "reward_terms"]
        for key, value in envs[0].rand.items():  # the resets' randomised model fields
            assert torch.equal(envs[1].rand[key], value), key
        assert [m.body_mass[1] for m in envs[1].physics._models] == [
            m.body_mass[1] for m in envs[0].physics._models
        ]
        resets += int(eager["done"].sum())
    assert resets >= 4  # the time limit alone ends every world's episode twice
    # each step's record and next root are tensors of their own: no later call of a package wrote them
    # (the root, the following step's input, took that step's action and "next")
    for step, copy, root, root_copy in kept:
        assert (step == copy).all()
        assert (root.exclude("next", "action") == root_copy.exclude("action")).all()
    # post-step, the reset's tensor work (start states included), the two as the step's tail, and the
    # placement each became one AOTInductor package, checked against eager at construction: no
    # fallback to torch.compile
    compiled = envs[1]
    assert all(
        isinstance(f, AotFunction)
        for f in (compiled._post_step_fn, compiled._reset_writes_fn, compiled._tail_fn, compiled._place_fn)
    )


def test_compile_is_refused_off_the_cpu():
    """On CUDA the task code replays as graphs; asking for both is an error naming the device."""
    with pytest.raises(ValueError, match="backend.compile is for the CPU.*cuda"):
        Go2Env._compile_task_code(SimpleNamespace(device=torch.device("cuda")))


def test_a_terrain_with_its_own_curriculum_state_keeps_the_step_in_parts():
    """terrain=author's curriculum keeps Python state a package would not see change: no tail."""
    env = SimpleNamespace(terrain=SimpleNamespace(update_curriculum=lambda env, where: None))
    assert Go2Env._tail_package(env) is None


def test_compiled_targets_clamp_and_a_nan_action_changes_nothing(walk_trot):
    """The compiled joint targets: clamped to [-1, 1], scaled about the default pose; a NaN action is
    refused before the physics and leaves the targets as they were (the same graph as above: cached)."""
    env = Go2Env(
        EnvConfig(max_episode_steps=8),
        WAVE,
        BackendConfig(name="mujoco", threads=1, compile=True),
        4,
        motion_lib=walk_trot,
    )
    assert isinstance(env._set_targets_fn, AotFunction)
    td = env.reset()
    td["action"] = torch.full((4, 12), 0.5)
    td["action"][1] = 3.0
    _, td = env.step_and_maybe_reset(td)
    want = torch.full((4, 12), 0.5)
    want[1] = 1.0
    assert torch.equal(env._action, want)
    torch.testing.assert_close(env.physics.ctrl, (env.default_pose + env.action_scale * want).double())
    action, ctrl = env._action.clone(), env.physics.ctrl.clone()
    td["action"] = torch.zeros(4, 12)
    td["action"][2, 5] = float("nan")
    with pytest.raises(NonFiniteActionError, match="NaN"):
        env.step_and_maybe_reset(td)
    assert torch.equal(env._action, action) and torch.equal(env.physics.ctrl, ctrl)


def test_a_step_that_draws_falls_back_to_torch_compile_and_matches_eager(caplog):
    """Random pushes draw from the env's generator inside the post-step, which Dynamo cannot capture
    whole: that function runs through torch.compile (with a warning naming it), the rest ahead of time."""
    cfg, backend = (
        EnvConfig(push_interval_s=0.1, max_episode_steps=8),
        BackendConfig(name="mujoco", threads=1),
    )
    with caplog.at_level("WARNING", logger="ampbench.envs.go2_env"):
        compiled = Go2Env(cfg, TerrainConfig(), dataclasses.replace(backend, compile=True), 4)
    assert "Go2Env._post_step cannot be captured whole" in caplog.text
    assert not isinstance(compiled._post_step_fn, AotFunction)
    assert isinstance(compiled._reset_writes_fn, AotFunction)
    eager = Go2Env(cfg, TerrainConfig(), backend, 4)
    tds = [compiled.reset(), eager.reset()]
    for _ in range(12):  # pushes every 5 steps, episodes of 8
        outs = []
        for k, env in enumerate((compiled, eager)):
            tds[k]["action"] = torch.full((4, 12), 0.3)
            full, tds[k] = env.step_and_maybe_reset(tds[k])
            outs.append(full["next"])
        torch.testing.assert_close(outs[0]["observation"], outs[1]["observation"], atol=1e-4, rtol=1e-4)
        torch.testing.assert_close(outs[0]["reward"], outs[1]["reward"], atol=1e-4, rtol=1e-4)
