"""Go2Env's step loop (envs/go2_step.py) against TorchRL's own step and step_mdp; the reset's draws."""

import pytest
import torch
from torchrl.envs import EnvBase
from torchrl.envs.utils import step_mdp

from ampbench.envs.config import BackendConfig, EnvConfig, RandomizationConfig, TerrainConfig
from ampbench.envs.go2 import robot
from ampbench.envs.go2_env import Go2Env
from ampbench.envs.motions.library import MotionLibrary

BACKEND = BackendConfig(name="mujoco", threads=1)


@pytest.fixture(scope="module")
def motion_lib():
    return MotionLibrary.from_names(["walk", "trot"], [1.0, 1.0], "cpu", robot.CONTROL_DT)


def make(n=6, terrain=None, motion_lib=None, **cfg):
    return Go2Env(EnvConfig(**cfg), terrain or TerrainConfig(), BACKEND, n, motion_lib=motion_lib, seed=3)


def _torchrl_step_and_maybe_reset(env, td):
    """TorchRL's EnvBase.step and step_mdp, then the env's own auto-reset of the done worlds."""
    full = EnvBase.step(env, td)
    root = step_mdp(full, keep_other=True, exclude_action=False)
    return full, env._auto_reset(dict(root.items()))


def _assert_same(a, b):
    assert set(a.keys(True, True)) == set(b.keys(True, True))
    assert a.batch_size == b.batch_size and a.device == b.device
    for key in a.keys(True, True):
        x, y = a.get(key), b.get(key)
        assert x.dtype == y.dtype and x.shape == y.shape, key
        torch.testing.assert_close(x, y, rtol=0, atol=0, msg=str(key))


@pytest.mark.parametrize("terrain", [TerrainConfig(), TerrainConfig(name="wave", tile_size=4.0)])
def test_step_and_maybe_reset_gives_torchrl_step_and_step_mdp(terrain):
    # short episodes and strong random actions: worlds end (falls, time-outs) and reset along the way
    ours, ref = make(terrain=terrain, max_episode_steps=12), make(terrain=terrain, max_episode_steps=12)
    td_ours, td_ref = ours.reset(), ref.reset()
    gen, resets = torch.Generator().manual_seed(0), 0
    for _ in range(40):
        action = torch.rand(6, robot.NUM_JOINTS, generator=gen) * 2 - 1
        for td in (td_ours, td_ref):  # a policy's extra outputs ride along; a root reward does not
            td["action"], td["sample_log_prob"] = action.clone(), action.sum(-1)
            td["reward"] = torch.ones(6, 1)
        full_ours, td_ours = ours.step_and_maybe_reset(td_ours)
        full_ref, td_ref = _torchrl_step_and_maybe_reset(ref, td_ref)
        _assert_same(full_ours, full_ref)
        _assert_same(td_ours, td_ref)
        resets += int(full_ours["next", "done"].sum())
        # the next root's tables are its own: writing into them leaves the step's record alone
        assert td_ours["reward_terms"] is not full_ours["next", "reward_terms"]
    assert resets >= 6
    assert "reward" not in td_ours.keys() and not td_ours["done"].any()


@pytest.mark.parametrize(
    "terrain",  # on waves every world that ends an episode moves up a level (the curriculum runs)
    [TerrainConfig(), TerrainConfig(name="wave", tile_size=4.0, curriculum=True, promote_threshold=-1.0)],
)
def test_the_step_tail_gives_the_post_step_then_the_auto_reset_bit_for_bit(terrain, motion_lib):
    """_step_tail (one package under backend.compile) run eagerly against the step in parts: the
    same step records, next roots, buffers, curriculum levels and per-world model fields."""
    ref, env = (make(terrain=terrain, motion_lib=motion_lib, max_episode_steps=10) for _ in range(2))
    env._tail_fn = env._step_tail
    tds = [e.reset() for e in (ref, env)]
    gen, resets = torch.Generator().manual_seed(1), 0
    for _ in range(30):
        action = torch.rand(6, robot.NUM_JOINTS, generator=gen) * 2 - 1
        outs = []
        for k, e in enumerate((ref, env)):
            tds[k]["action"] = action.clone()
            full, tds[k] = e.step_and_maybe_reset(tds[k])
            outs.append(full)
        _assert_same(outs[1], outs[0])
        _assert_same(tds[1], tds[0])
        for name in ("levels", "columns", "tracking_sum", "episode_steps", "feet_air", "last_joint_vel"):
            assert torch.equal(getattr(env, name), getattr(ref, name)), name
        assert torch.equal(env.physics.qpos, ref.physics.qpos)
        resets += int(outs[0]["next", "done"].sum())
    assert resets >= 6
    if terrain.curriculum:
        assert env.levels.max() > 0
    for a, b in zip(env.physics._models, ref.physics._models):
        assert a.body_mass[1] == b.body_mass[1] and (a.actuator_gainprm == b.actuator_gainprm).all()


def test_step_and_maybe_reset_refuses_a_tensordict_with_next_or_the_wrong_batch():
    env = make(2)
    td = env.reset()
    td["action"] = torch.zeros(2, robot.NUM_JOINTS)
    full, _ = env.step_and_maybe_reset(td)
    with pytest.raises(ValueError, match="no 'next' entry"):
        env.step_and_maybe_reset(full)
    with pytest.raises(ValueError, match=r"batch size \(2,\).*got batch size \(1,\)"):
        env.step_and_maybe_reset(env.reset()[:1])


@pytest.mark.parametrize(
    "terrain, randomization, from_motion",
    [
        (TerrainConfig(), RandomizationConfig(), False),
        (TerrainConfig(name="wave", tile_size=4.0), RandomizationConfig(), True),
        (TerrainConfig(), RandomizationConfig(enabled=False), True),
    ],
)
def test_the_reset_draw_is_the_layouts_separate_draws_in_order(
    terrain, randomization, from_motion, motion_lib
):
    env = make(5, terrain, motion_lib if from_motion else None, randomization=randomization)
    start = env.rng.get_state()
    draws = env._split_draws(env._reset_draws())
    after_draws = env.rng.get_state()
    env.rng.set_state(start)
    # the random stream of one draw per layout entry (before issue 30), each scaled to its range by hand
    separate = {
        name: lo + (hi - lo) * torch.rand(shape, generator=env.rng)
        for name, shape, lo, hi in env._draw_layout()
    }
    assert torch.equal(env.rng.get_state(), after_draws)
    assert draws.keys() == separate.keys()
    for name, value in separate.items():
        assert torch.equal(draws[name], value), name
    assert ("noise" in draws) == (not from_motion) and ("jitter" in draws) == (terrain.name == "wave")
    assert ("clip" in draws) == ("phase" in draws) == from_motion
    assert ("friction" in draws) == randomization.enabled
    assert sum(v.numel() for v in draws.values()) == env._draw_total()
    for name, _, lo, hi in env._draw_layout():
        assert draws[name].min() >= lo and draws[name].max() <= hi, name


def test_reset_states_come_from_the_envs_generator_at_the_layouts_uniforms(motion_lib):
    """The motion library's (clip, phase) uniforms are the reset draw's own: the env's seed alone
    decides its start states, whatever the learner draws from torch's global generator."""
    seen = {}

    class Recorder:  # the library, recording the uniforms the reset states are made from
        clip_speeds, mean_base_height = motion_lib.clip_speeds, motion_lib.mean_base_height
        joint_pos_bounds = motion_lib.joint_pos_bounds

        def reset_states_at(self, u_clip, u_phase):
            seen["u"] = (u_clip.clone(), u_phase.clone())
            return motion_lib.reset_states_at(u_clip, u_phase)

    env = make(5, motion_lib=Recorder())
    env.reset()
    qpos = env.physics.qpos.clone()
    flagged = torch.tensor([False, True, False, True, False])
    start, global_state = env.rng.get_state(), torch.get_rng_state()
    env.reset(env.full_done_spec.zero().update({"_reset": flagged[:, None]}))
    assert torch.equal(torch.get_rng_state(), global_state)  # nothing from the global stream
    env.rng.set_state(start)
    by_hand = torch.rand(env._draw_total(), generator=env.rng)  # the layout's first entries: clip, phase
    assert [name for name, *_ in env._draw_layout()][:2] == ["clip", "phase"]
    assert torch.equal(seen["u"][0], by_hand[:5]) and torch.equal(seen["u"][1], by_hand[5:10])
    assert torch.equal(env.physics.qpos[~flagged], qpos[~flagged])
    assert not torch.equal(env.physics.qpos[flagged], qpos[flagged])
