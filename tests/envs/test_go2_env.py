"""Go2Env on the MuJoCo C backend: specs, transitions, resets, randomisation, curriculum, bad input."""

from types import SimpleNamespace

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from ampbench.envs import rotations as rot
from ampbench.envs.config import BackendConfig, EnvConfig, RandomizationConfig, TerrainConfig
from ampbench.envs.features import AMP_LAYOUT
from ampbench.envs.go2 import robot
from ampbench.envs.go2_env import Go2Env

BACKEND = BackendConfig(name="mujoco", threads=1)


def make(n=4, terrain=None, **cfg):
    return Go2Env(EnvConfig(**cfg), terrain or TerrainConfig(), BACKEND, n, seed=0)


@pytest.mark.parametrize(
    "terrain, obs_dim",
    [(TerrainConfig(), 28), (TerrainConfig(name="wave", in_observation=True, tile_size=4.0), 30)],
)
def test_check_env_specs(terrain, obs_dim):
    env = make(3, terrain)
    check_env_specs(env)
    assert env.observation_spec["observation"].shape == (3, obs_dim)
    assert env.observation_spec["amp_obs"].shape == (3, AMP_LAYOUT.dim)
    assert env.control_dt == pytest.approx(0.03)
    # the std floor is min_std x range (radians) at Escontrela et al.'s action scale 0.25: at the
    # default scale (0.5, 1.5, 1.0) the range in action units is range x 0.25 / scale
    hip, front_thigh, rear_thigh, calf = 2.0944 / 2, 5.0615 / 6, 5.0615 / 6, 1.88494 / 4
    expected = torch.tensor([hip, front_thigh, calf] * 2 + [hip, rear_thigh, calf] * 2)
    torch.testing.assert_close(env.action_joint_range, expected, atol=1e-4, rtol=0)


def test_obs_extra_widens_observation():
    env = make(2, obs_extra=["last_action", "base_lin_vel"])
    assert env.observation_spec["observation"].shape == (2, 28 + 12 + 3)


def test_reward_is_sum_of_terms_and_tracking_ratio():
    env = make(3)
    td = env.reset()
    td["action"] = torch.zeros(3, 12)
    out = env.step(td)["next"]
    terms = out["reward_terms"]
    total = sum(terms[k] for k in terms.keys())
    torch.testing.assert_close(out["reward"][:, 0], total)
    torch.testing.assert_close(out["tracking_ratio"], terms["tracking_lin_vel_x"] / (240.0 * env.control_dt))
    assert set(terms.keys()) == {
        k for k, v in vars(EnvConfig().rewards).items() if v != 0
    }  # scale 0: left out


class SnapshotEnv(Go2Env):
    """Records the state just before each automatic reset."""

    def _reset_masked(self):
        self.before_reset = self.inspect()
        return super()._reset_masked()


def test_next_amp_obs_is_the_pre_reset_state():
    env = SnapshotEnv(EnvConfig(max_episode_steps=3), TerrainConfig(), BACKEND, 2, seed=0)
    td = env.reset()
    for i in range(3):
        td["action"] = torch.full((2, 12), 0.3)
        full, td = env.step_and_maybe_reset(td)
    assert full["next", "truncated"].all() and not full["next", "terminated"].any()
    s = env.before_reset  # independent features of the final state, from the raw inspection
    foot = rot.quat_rotate_inverse(
        s["base_quat"][:, None].expand(-1, 4, 4), s["foot_pos"] - s["base_pos"][:, None]
    )
    expect = torch.cat(
        [
            s["base_pos"][:, 2:3],
            s["base_lin_vel"],
            s["base_ang_vel"],
            s["joint_pos"],
            s["joint_vel"],
            foot.reshape(2, 12),
        ],
        -1,
    )
    torch.testing.assert_close(full["next", "amp_obs"], expect, atol=1e-5, rtol=1e-5)
    assert (td["amp_obs"] - expect).abs().max() > 1e-2  # the root now holds the new episode's first state
    assert (env.episode_steps == 0).all()


def test_time_limit_truncates_not_terminates():
    env = make(2, max_episode_steps=2)
    td = env.reset()
    td["action"] = torch.zeros(2, 12)
    first, td = env.step_and_maybe_reset(td)
    assert not first["next", "done"].any()
    td["action"] = torch.zeros(2, 12)
    second = env.step(td)["next"]
    assert second["truncated"].all() and second["done"].all() and not second["terminated"].any()


def test_exploding_world_is_terminated_and_counted():
    env = make(2)
    td = env.reset()
    env.physics.qvel[1, 0] = 1e4
    td["action"] = torch.zeros(2, 12)
    full, td = env.step_and_maybe_reset(td)
    assert full["next", "terminated"][:, 0].tolist() == [False, True]
    assert env.bad_world_count == 1
    assert torch.isfinite(full["next", "observation"]).all() and full["next", "reward"][1, 0] == 0
    assert env.physics.qvel[1].abs().max() < 10  # reset to a fresh state


def test_auto_reset_resets_only_done_worlds():
    """The step_and_maybe_reset override (no host-side done.any()) keeps TorchRL's auto-reset contract."""
    env = make(4, max_episode_steps=50)
    td = env.reset()
    td["action"] = torch.full((4, 12), 0.1)
    _, td = env.step_and_maybe_reset(td)
    env.physics.qvel[2, 0] = 1e4  # world 2 explodes on the next step
    td["action"] = torch.full((4, 12), 0.1)
    full, root = env.step_and_maybe_reset(td)
    assert full["next", "done"][:, 0].tolist() == [False, False, True, False]
    keep = torch.tensor([0, 1, 3])
    for key in ("observation", "amp_obs"):
        torch.testing.assert_close(root[key][keep], full["next", key][keep], atol=0, rtol=0)
    now_obs, now_amp = env._observe(env._read_state())
    torch.testing.assert_close(root["observation"][2], now_obs[2])  # the new episode's first state
    torch.testing.assert_close(root["amp_obs"][2], now_amp[2])
    assert (root["observation"][2] - full["next", "observation"][2]).abs().max() > 1e-3
    assert env.episode_steps.tolist() == [2, 2, 0, 2]
    assert not root["done"].any() and not root["terminated"].any() and not root["truncated"].any()
    assert "next" not in root.keys() and root["action"].shape == (4, 12)


def test_episode_return_and_length_accumulate_and_restart():
    env = make(2, max_episode_steps=3)
    td = env.reset()
    assert td["episode_reward"].abs().sum() == 0 and td["step_count"].sum() == 0
    rewards = []
    for i in range(3):
        td["action"] = torch.full((2, 12), 0.2)
        full, td = env.step_and_maybe_reset(td)
        rewards.append(full["next", "reward"])
        torch.testing.assert_close(full["next", "episode_reward"], sum(rewards))
        assert full["next", "step_count"].flatten().tolist() == [i + 1, i + 1]
    assert full["next", "truncated"].all()
    assert td["episode_reward"].abs().sum() == 0 and td["step_count"].sum() == 0  # new episodes


def test_randomisation_in_range_differs_across_worlds_and_reaches_physics():
    env = make(16)
    env.reset()
    r = RandomizationConfig()
    for name in ("added_base_mass", "pd_gain_factor", "friction"):
        v = env.rand[name]
        lo, hi = getattr(r, name)
        assert (v >= lo).all() and (v <= hi).all()
        assert v.unique().numel() == 16
    models = env.physics._models
    for i in (0, 7):
        assert models[i].body_mass[1] == pytest.approx(
            robot.BASE_MASS + float(env.rand["added_base_mass"][i]), 1e-6
        )
        assert models[i].actuator_gainprm[0, 0] == pytest.approx(
            20.0 * float(env.rand["pd_gain_factor"][i]), 1e-6
        )
        assert models[i].geom_friction[0, 0] == pytest.approx(float(env.rand["friction"][i]), 1e-6)


def test_randomisation_off_keeps_nominal_model():
    env = make(2, randomization=RandomizationConfig(enabled=False))
    env.reset()
    assert env.physics._models is None


def test_curriculum_moves_world_up_at_threshold():
    terrain = TerrainConfig(
        name="wave", curriculum=True, tile_size=4.0, promote_threshold=0.6, demote_threshold=0.3
    )
    env = make(3, terrain, max_episode_steps=100)
    env.reset()
    assert env.levels.tolist() == [0, 0, 0]
    env.tracking_sum[:] = torch.tensor([60.0, 59.9, 10.0])
    env.reset(TensorDict({"_reset": torch.ones(3, 1, dtype=torch.bool)}, batch_size=[3]))
    assert env.levels.tolist() == [1, 0, 0]  # score 0.6 promotes, 0.599 does not, 0.1 stays at the floor
    torch.testing.assert_close(env.level_distribution()[:2], torch.tensor([2 / 3, 1 / 3]))
    env.tracking_sum[:] = torch.tensor([10.0, 0.0, 0.0])
    env.reset(TensorDict({"_reset": torch.tensor([[True], [False], [False]])}, batch_size=[3]))
    assert env.levels.tolist() == [0, 0, 0]  # below the demote threshold: back down


def test_fixed_command_and_sampled_range():
    env = make(64)
    td = env.reset()
    lo, hi = env.command_range
    assert (td["observation"][:, 0] >= lo).all() and (td["observation"][:, 0] <= hi).all()
    assert td["observation"][:, 0].std() > 0.1
    env.set_command(0.7)
    td = env.reset()
    assert (td["observation"][:, 0] == 0.7).all()
    env.set_command(None)
    assert env.reset()["observation"][:, 0].std() > 0.1


def test_inspect_contract():
    env = make(2)
    env.reset()
    s = env.inspect()
    shapes = {
        "base_pos": (2, 3),
        "base_quat": (2, 4),
        "base_lin_vel": (2, 3),
        "base_ang_vel": (2, 3),
        "joint_pos": (2, 12),
        "joint_vel": (2, 12),
        "foot_pos": (2, 4, 3),
        "foot_contact_force": (2, 4),
        "body_pos": (2, 13, 3),
        "body_quat": (2, 13, 4),
        "command": (2,),
    }
    assert {k: tuple(v.shape) for k, v in s.items() if k in shapes} == shapes
    assert env.body_names[0] == "base" and len(env.body_names) == 13
    torch.testing.assert_close(s["body_pos"][:, 0], s["base_pos"])


def test_reset_from_motion_library_state():
    state = SimpleNamespace(
        root_pos=torch.tensor([[0.0, 0.0, 0.31]]),
        root_quat=torch.tensor([[1.0, 0, 0, 0]]),
        base_lin_vel=torch.tensor([[0.8, 0.0, 0.0]]),
        base_ang_vel=torch.zeros(1, 3),
        joint_pos=torch.tensor(robot.DEFAULT_POSE[None], dtype=torch.float32),
        joint_vel=torch.full((1, 12), 0.5),
    )
    lib = SimpleNamespace(
        clip_speeds=torch.tensor([0.5, 1.4]),
        mean_base_height=0.31,
        joint_pos_bounds=(state.joint_pos[0], state.joint_pos[0]),
        reset_states_at=lambda u_clip, u_phase: SimpleNamespace(
            **{k: v.expand(len(u_clip), -1).clone() for k, v in vars(state).items()}
        ),
    )
    env = Go2Env(EnvConfig(), TerrainConfig(), BACKEND, 2, motion_lib=lib, seed=0)
    env.reset()
    assert env.command_range == pytest.approx((0.4, 1.5))
    assert env.term_params.base_height_target == pytest.approx(0.31)
    s = env.inspect()
    torch.testing.assert_close(s["base_lin_vel"], torch.tensor([[0.8, 0.0, 0.0]] * 2))
    torch.testing.assert_close(s["joint_vel"], torch.full((2, 12), 0.5))
    assert s["base_pos"][:, 2].tolist() == pytest.approx([0.31, 0.31])


@pytest.mark.parametrize(
    "kwargs, msg",
    [
        (dict(terrain=TerrainConfig(name="stairs")), "unknown terrain 'stairs'"),
        (dict(n=0), "num_envs must be a positive integer"),
        (dict(n=-3), "num_envs must be a positive integer"),
        (dict(obs_extra=["foo"]), "unknown env.obs_extra"),
        (dict(action_scale=[0.5, 1.5]), r"env.action_scale must be 3 positive values .* got \[0.5, 1.5\]"),
        (dict(action_scale=[0.5, 0.0, 1.0]), "env.action_scale must be 3 positive values"),
    ],
)
def test_bad_construction(kwargs, msg):
    with pytest.raises(ValueError, match=msg):
        make(**kwargs)


def test_action_is_a_pd_target_offset_per_joint_type_clamped_to_the_box():
    env = make(2, action_scale=[0.5, 1.5, 1.0])
    td = env.reset()
    action = torch.zeros(2, 12)
    action[0, :3] = torch.tensor([0.2, -0.4, 0.6])  # FL hip, thigh, calf
    action[1, 9:] = torch.tensor([3.0, -2.0, 0.5])  # RR: out of the box on hip and thigh
    td["action"] = action
    env.step(td)
    target = torch.tensor(robot.DEFAULT_POSE, dtype=torch.float32).repeat(2, 1)
    target[0, :3] += torch.tensor([0.5 * 0.2, 1.5 * -0.4, 1.0 * 0.6])
    target[1, 9:] += torch.tensor([0.5 * 1.0, 1.5 * -1.0, 1.0 * 0.5])
    torch.testing.assert_close(env.physics.ctrl.float(), target)


def test_shipped_clips_are_inside_the_action_box_and_a_narrow_box_warns():
    from ampbench.envs.go2_setup import reference_action_extent
    from ampbench.envs.motions.library import MotionLibrary

    lib = MotionLibrary.from_names(["walk", "trot"], [1, 1], "cpu", 0.03)
    default = torch.tensor(robot.DEFAULT_POSE, dtype=torch.float32)
    lo, hi = lib.joint_pos_bounds
    # rear thigh: default 1.0, the trot clip reaches -0.083 -> |action| 1.083 / 1.5 at the default scale
    extent = reference_action_extent(lib, default, make(1).action_scale)
    assert float(extent[7]) == pytest.approx(max(1.0 - float(lo[7]), float(hi[7]) - 1.0) / 1.5)
    assert float(extent.max()) < 0.8  # room left for the PD sag under load (~0.2 rad on the calf)
    with pytest.warns(
        UserWarning, match=r"cannot reach the reference clips: \w+_thigh needs \|action\| [3-9]\."
    ):
        Go2Env(EnvConfig(action_scale=[0.25] * 3), TerrainConfig(), BACKEND, 1, motion_lib=lib, seed=0)


def test_bad_actions():
    env = make(2)
    td = env.reset()
    td["action"] = torch.zeros(2, 11)
    with pytest.raises(ValueError, match=r"action must have shape \(2, 12\)"):
        env._step(td)
    td["action"] = torch.zeros(2, 12)
    td["action"][0, 3] = float("nan")
    action, ctrl = env._action.clone(), env.physics.ctrl.clone()
    with pytest.raises(ValueError, match="NaN"):
        env.step(td)
    # refused before anything is written: the next step starts from the same targets
    assert torch.equal(env._action, action) and torch.equal(env.physics.ctrl, ctrl)


def test_termination_rules_on_constructed_state():
    env = make(4)
    sensor = torch.zeros(4, env.model.nsensordata)
    sensor[1, 12] = 50.0  # base touch
    sensor[2, 5] = 3.0  # FR thigh touch
    st = {
        "base_height": torch.tensor([0.30, 0.30, 0.30, 0.10]),
        "gravity": torch.tensor([[0.0, 0.0, -1.0], [0.0, 0.0, -1.0], [0.0, 0.0, -1.0], [0.0, 0.0, -1.0]]),
    }
    assert env._terminated(st, sensor).tolist() == [False, True, True, True]
    st["base_height"][3] = 0.3
    st["gravity"][0] = torch.tensor([0.0, -0.85, -0.53])  # rolled ~58 degrees
    assert env._terminated(st, sensor).tolist() == [True, True, True, False]


def test_upside_down_robot_touches_with_base_and_terminates():
    env = make(1, randomization=RandomizationConfig(enabled=False))
    td = env.reset()
    env.physics.qpos[0, 2] = 0.055  # trunk (half height 0.057) resting on the ground
    env.physics.qpos[0, 3:7] = torch.tensor([0.0, 1.0, 0.0, 0.0], dtype=torch.float64)  # 180 deg about x
    td["action"] = torch.zeros(1, 12)
    out = env.step(td)["next"]
    assert env.physics.sensordata[0, 12] > 10.0
    assert out["terminated"].item() and not out["truncated"].item()


def test_partial_reset_touches_only_flagged_worlds():
    env = make(4, max_episode_steps=50)
    td = env.reset()
    td["action"] = torch.full((4, 12), 0.2)
    for _ in range(3):
        env.step(td)
    qpos, cmd = env.physics.qpos.clone(), env.command.clone()
    rand = {k: v.clone() for k, v in env.rand.items()}
    steps = env.episode_steps.clone()
    mask = torch.tensor([[False], [True], [False], [False]])
    env.reset(TensorDict({"_reset": mask}, batch_size=[4]))
    keep = torch.tensor([0, 2, 3])
    torch.testing.assert_close(env.physics.qpos[keep], qpos[keep], atol=0, rtol=0)
    torch.testing.assert_close(env.command[keep], cmd[keep], atol=0, rtol=0)
    assert env.episode_steps.tolist() == [int(steps[0]), 0, int(steps[2]), int(steps[3])]
    assert not torch.equal(env.physics.qpos[1], qpos[1])
    for k in rand:
        assert torch.equal(env.rand[k][keep], rand[k][keep]) and not torch.equal(env.rand[k][1], rand[k][1])
    assert env.physics._models[1].body_mass[1] == pytest.approx(
        robot.BASE_MASS + float(env.rand["added_base_mass"][1])
    )


def test_reset_features_match_the_motion_librarys():
    library = pytest.importorskip("ampbench.envs.motions.library")
    lib = library.MotionLibrary.from_names(["walk", "trot"], [1.0, 1.0], "cpu", 0.03)

    class Recorder:
        clip_speeds, mean_base_height, joint_pos_bounds = (
            lib.clip_speeds,
            lib.mean_base_height,
            lib.joint_pos_bounds,
        )

        def reset_states_at(self, u_clip, u_phase):
            self.last = lib.reset_states_at(u_clip, u_phase)
            return self.last

    rec = Recorder()
    env = Go2Env(EnvConfig(), TerrainConfig(), BACKEND, 32, motion_lib=rec, seed=0)
    td = env.reset()
    ref = lib.features(rec.last)  # the expert side of the discriminator, same layout
    sl = AMP_LAYOUT.slices()
    for name in ("base_height", "base_lin_vel", "base_ang_vel", "joint_pos", "joint_vel"):
        torch.testing.assert_close(td["amp_obs"][:, sl[name]], ref[:, sl[name]], atol=1e-5, rtol=1e-5)
    assert (
        td["amp_obs"][:, sl["foot_pos"]] - ref[:, sl["foot_pos"]]
    ).abs().max() < 2e-3  # FK vs clip's stored feet


def test_terrain_parameters_in_observation():
    terrain = TerrainConfig(
        name="wave", curriculum=False, in_observation=True, tile_size=4.0, spawn_jitter=0.5
    )
    env = make(16, terrain)
    obs = env.reset()["observation"]
    i, j, inside = env.terrain.tile_of(env.inspect()["base_pos"][:, :2])
    assert inside.all()
    torch.testing.assert_close(obs[:, -2], env.terrain.amplitudes[i] / 0.015)  # share of the top A = 3 cm / 2
    torch.testing.assert_close(obs[:, -1], env.terrain.wavelengths[j])
    assert obs[:, -2].unique().numel() > 1  # fixed waves: worlds spread over the levels


def test_graph_plumbing_runs_eagerly_on_cpu():
    """The CUDA-graph code path (static outputs cloned, masked reset) without the capture itself."""
    ref, env = make(4, max_episode_steps=3), make(4, max_episode_steps=3)
    env._make_graphs(eager=True)
    tds = [e.reset() for e in (ref, env)]
    for _ in range(7):
        outs = []
        for k, e in enumerate((ref, env)):
            tds[k]["action"] = torch.full((4, 12), 0.1)
            full, tds[k] = e.step_and_maybe_reset(tds[k])
            outs.append(full)
        torch.testing.assert_close(outs[0]["next", "amp_obs"], outs[1]["next", "amp_obs"])
        torch.testing.assert_close(tds[0]["observation"], tds[1]["observation"])
