"""legged_gym's environment options (envs/options.py): each against a value worked out by hand."""

import math

import pytest
import numpy as np
import torch
from tensordict import TensorDict

from ampbench.envs import options as O
from ampbench.envs.backends.base import pd_params
from ampbench.envs.config import BackendConfig, EnvConfig, ObsNoiseConfig, RandomizationConfig, TerrainConfig
from ampbench.envs.go2_env import Go2Env

BACKEND = BackendConfig(name="mujoco", threads=1)
OFF = RandomizationConfig(enabled=False)


def make(n=2, **cfg):
    cfg.setdefault("randomization", OFF)
    return Go2Env(EnvConfig(**cfg), TerrainConfig(), BACKEND, n, seed=0)


def step(env, td, action=0.0):
    td["action"] = torch.full((env.n, 12), action)
    full, td = env.step_and_maybe_reset(td)
    return full, td


# ----- pure functions -----
def test_episode_length_and_intervals_in_steps():
    assert O.episode_steps(EnvConfig(episode_length_s=20.0), 0.03) == 667  # ceil(666.67), legged_gym
    assert O.episode_steps(EnvConfig(max_episode_steps=50), 0.03) == 50
    assert O.seconds_to_steps(10.0, 0.03) == 333 and O.seconds_to_steps(None, 0.03) == 0


def test_noise_vector_scales_by_level_and_obs_scale():
    cfg = EnvConfig(
        obs_extra=["last_action", "base_lin_vel", "base_ang_vel"],
        lin_vel_obs_scale=2.0,
        ang_vel_obs_scale=0.25,
        noise=ObsNoiseConfig(
            level=1.0, lin_vel=0.1, ang_vel=0.3, gravity=0.05, joint_pos=0.03, joint_vel=1.5
        ),
    )
    v = O.noise_vector(cfg, O.obs_layout(cfg, False), "cpu")
    # command 1 | joint pos 12 | joint vel 12 (1.5 x 0.05) | gravity 3 | last action 12 |
    # lin 3 (0.1 x 2) | ang 3 (0.3 x 0.25)
    want = [0.0] + [0.03] * 12 + [0.075] * 12 + [0.05] * 3 + [0.0] * 12 + [0.2] * 3 + [0.075] * 3
    torch.testing.assert_close(v, torch.tensor(want))
    assert O.noise_vector(EnvConfig(), O.obs_layout(EnvConfig(), False), "cpu") is None


def test_height_scan_rotates_points_by_yaw():
    pts = torch.tensor([[1.0, 0.0], [0.0, 0.5]])
    pos = torch.tensor([[2.0, 3.0, 0.8]])
    yaw = math.pi / 2
    quat = torch.tensor([[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]])

    def ground(xy):
        return 0.1 * xy[:, 0]  # h = 0.1 x world x

    got = O.height_scan(pos, quat, pts, ground, 0.5, 5.0)
    # yaw 90 deg: (1, 0) -> world (2, 4), h 0.2; (0, 0.5) -> world (1.5, 3), h 0.15
    torch.testing.assert_close(got, torch.tensor([[(0.8 - 0.5 - 0.2) * 5, (0.8 - 0.5 - 0.15) * 5]]))
    low = O.height_scan(torch.tensor([[0.0, 0.0, -2.0]]), quat, pts, None, 0.5, 5.0)
    torch.testing.assert_close(low, torch.full((1, 2), -5.0))  # clipped at -1 before the scale


def test_contacts_due_positive_push_buckets_combine():
    sensor = torch.zeros(2, 13)
    sensor[0, 9] = 1.5  # a calf
    sensor[1, 4] = 0.9  # a thigh, below 1 N
    calf_base = torch.tensor([8, 9, 10, 11, 12])
    assert O.contact_terminated(sensor, calf_base, 1.0).tolist() == [True, False]
    assert O.due(torch.tensor([0, 3, 4, 6]), 3).tolist() == [True, True, False, True]
    assert O.only_positive(torch.tensor([-0.5, 0.25])).tolist() == [0.0, 0.25]
    g = torch.Generator().manual_seed(0)
    q = torch.zeros(3, 18)
    pushed = O.pushed_velocity(q, torch.tensor([True, False, True]), 1.0, g)
    assert (
        pushed[1].abs().sum() == 0
        and (pushed[[0, 2], :2].abs() > 0).all()
        and (pushed[:, :2].abs() <= 1).all()
    )
    assert pushed[:, 2:].abs().sum() == 0
    values = torch.tensor([0.3, 0.7, 1.1])
    picked = O.bucketed(values, 50, g)
    assert set(picked.tolist()) <= set(values.tolist()) and picked.unique().numel() == 3
    a, b = torch.tensor([1.0]), torch.tensor([0.5])
    assert [float(O.combine_friction(a, b, m)) for m in ("average", "max", "multiply")] == [0.75, 1.0, 0.5]


def test_pd_params_scale_kp_and_kd_per_joint_apart():
    kp, bias = torch.full((3,), 20.0), torch.tensor([[-20.0, -0.5]] * 3)
    f = torch.tensor([[[0.9, 1.0, 1.1], [0.5, 1.0, 2.0]]])  # [K=1, (Kp, Kd), nu=3]
    gain, b = pd_params((kp, bias), f)
    torch.testing.assert_close(gain, torch.tensor([[18.0, 20.0, 22.0]]))
    torch.testing.assert_close(b, torch.tensor([[[-18.0, -0.25], [-20.0, -0.5], [-22.0, -1.0]]]))
    # numpy arrays (the MuJoCo C backend's reset rows) give the same numbers, for both factor shapes
    for factor in (f, torch.tensor([0.5, 2.0])):
        want = pd_params((kp, bias), factor)
        got = pd_params((kp.numpy(), bias.numpy()), factor.numpy())
        for w, g in zip(want, got):
            assert isinstance(g, np.ndarray) and np.array_equal(w.numpy(), g)


def test_bad_option_values_are_refused():
    for cfg, key in (
        (EnvConfig(termination_contacts=["tail"]), "termination_contacts"),
        (EnvConfig(randomization=RandomizationConfig(at_creation=["gravity"])), "at_creation"),
        (EnvConfig(randomization=RandomizationConfig(friction_combine="min")), "friction_combine"),
        (EnvConfig(randomization=RandomizationConfig(kp_factor=[1.1, 0.9])), "kp_factor"),
        (EnvConfig(command_resample_s=0.0), "command_resample_s"),
    ):
        with pytest.raises(ValueError, match=key):
            O.check_options(cfg)


# ----- through the env -----
def test_observation_options():
    env = make(2, obs_extra=["last_action"], command_obs_scale=2.0, height_scan=True)
    td = env.reset()
    assert env.observation_spec["observation"].shape == (2, 28 + 12 + 187)
    full, td = step(env, td, 0.3)
    obs = full["next", "observation"]
    torch.testing.assert_close(obs[:, 0], 2 * env.command)
    torch.testing.assert_close(obs[:, 28:40], torch.full((2, 12), 0.3))  # last action
    z = env.inspect()["base_pos"][:, 2:3]
    torch.testing.assert_close(obs[:, 40:], ((z - 0.5).clamp(-1, 1) * 5).expand(2, 187))  # flat ground: h = 0


def test_uniform_noise_on_joint_positions():
    env = make(4, noise=ObsNoiseConfig(level=1.0, joint_pos=0.03))
    full, _ = step(env, env.reset())
    st = env.inspect()
    err = full["next", "observation"][:, 1:13] - (st["joint_pos"] - env.default_pose)
    assert err.abs().max() <= 0.03 + 1e-6 and err.abs().min() > 0
    torch.testing.assert_close(full["next", "observation"][:, 0], env.command)  # command slot has no noise


def test_episode_length_in_seconds_truncates():
    env = make(1, episode_length_s=0.1)  # ceil(0.1 / 0.03) = 4 steps
    td = env.reset()
    for i in range(4):
        full, td = step(env, td)
    assert env.cfg.max_episode_steps == 4 and bool(full["next", "truncated"].all())


def test_command_resampled_every_n_seconds():
    env = make(3, command_resample_s=0.09, command_range=[0.0, 1.0])  # every 3 steps
    td = env.reset()
    env.command.fill_(5.0)  # outside the range: any resample shows
    seen = []
    for _ in range(3):
        _, td = step(env, td)
        seen.append(env.command.clone())
    assert (seen[0] == 5.0).all() and (seen[1] == 5.0).all()
    assert ((seen[2] >= 0) & (seen[2] <= 1)).all()


def test_only_positive_rewards_clip_the_sum():
    scales = dict(tracking_lin_vel_x=0.0)
    from ampbench.envs.config import RewardScales

    base = make(2, rewards=RewardScales(**scales))
    clipped = make(2, rewards=RewardScales(**scales), only_positive_rewards=True)
    r0 = step(base, base.reset(), 0.5)[0]["next", "reward"]
    r1 = step(clipped, clipped.reset(), 0.5)[0]["next", "reward"]
    assert (r0 < 0).all() and (r1 == 0).all()


def test_base_height_target_and_soft_limit_fraction():
    env = make(1, base_height_target=0.32, soft_dof_pos_limit=0.5)
    assert env.term_params.base_height_target == 0.32
    from ampbench.envs.go2 import robot

    mid = (robot.JOINT_LOWER[0] + robot.JOINT_UPPER[0]) / 2
    half = (robot.JOINT_UPPER[0] - robot.JOINT_LOWER[0]) / 2 * 0.5
    assert float(env.term_params.soft_upper[0]) == pytest.approx(mid + half, abs=1e-6)


def test_termination_contacts_named_bodies():
    env = make(1, termination_contacts=["base", "calf"], termination_contact_force=5.0)
    assert env.opts.contact_index.tolist() == [12, 8, 9, 10, 11]
    assert make(1).opts.contact_index is None  # default: Go2Env's own base-or-thigh rule


def test_random_pushes_set_base_xy_velocity():
    env = make(4, push_interval_s=0.03, push_max_vel=1.0)  # every step
    _, td = step(env, env.reset())
    v = env.physics.qvel[:, :2]
    assert (v.abs() <= 1).all() and v.abs().min() > 0 and v.unique().numel() == 8


def test_per_joint_gains_robot_friction_and_draws_at_creation():
    r = RandomizationConfig(
        kp_factor=[0.9, 1.1],
        kd_factor=[0.5, 0.6],
        robot_friction=[0.25, 1.75],
        robot_friction_buckets=4,
        friction=[1.0, 1.0],
        at_creation=["added_base_mass"],
    )
    env = make(6, randomization=r)
    env.reset()
    kp, kd, m = env.rand["kp_factor"], env.rand["kd_factor"], env.physics._models
    assert kp[0].unique().numel() == 12 and ((kd >= 0.5) & (kd <= 0.6)).all()
    for i in (0, 5):
        torch.testing.assert_close(torch.as_tensor(m[i].actuator_gainprm[:, 0]), 20.0 * kp[i].double())
        torch.testing.assert_close(torch.as_tensor(m[i].actuator_biasprm[:, 2]), -0.5 * kd[i].double())
        fr = float(env.rand["robot_friction"][i])
        assert fr in env.opts.buckets.tolist() and m[i].geom_friction[0, 0] == pytest.approx(
            (1.0 + fr) / 2, 1e-6
        )
    mass, gains = env.rand["added_base_mass"].clone(), kp.clone()
    env.reset(TensorDict({"_reset": torch.ones(6, 1, dtype=torch.bool)}, batch_size=[6]))
    torch.testing.assert_close(env.rand["added_base_mass"], mass)  # once, at creation
    assert not torch.equal(env.rand["kp_factor"], gains)  # again at each reset


def test_options_run_through_the_graph_plumbing():
    env = make(
        2, command_resample_s=0.03, push_interval_s=0.06, noise=ObsNoiseConfig(level=1.0, gravity=0.05)
    )
    env._make_graphs(eager=True)
    td = env.reset()
    for _ in range(3):
        full, td = step(env, td)
    assert torch.isfinite(full["next", "observation"]).all()
