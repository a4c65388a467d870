"""Surface planes (terrain.contact=surface): tangent planes against hand-computed surfaces, the
geoms' centres against MuJoCo's, and a flat wave level moving exactly as flat ground."""

import math

import mujoco
import pytest
import torch

from ampbench.envs import rotations
from ampbench.envs.config import BackendConfig, EnvConfig, RandomizationConfig, TerrainConfig
from ampbench.envs.surface_planes import FD_STEP, SurfacePlanes, plane_poses, stencil
from ampbench.envs.go2 import robot
from ampbench.envs.go2.model import SENSOR_FOOT
from ampbench.envs.go2_env import Go2Env
from ampbench.envs.terrain import WaveTerrain, validate

Z = torch.tensor([0.0, 0.0, 1.0])


def test_tangent_plane_of_a_tilted_plane_is_that_plane():
    a, b, c = 0.3, -0.2, 0.05  # h = a x + b y + c
    xy = torch.tensor([[0.0, 0.0], [1.5, -2.0], [-0.7, 0.4]])
    pos, quat = plane_poses(xy, lambda p: a * p[:, 0] + b * p[:, 1] + c, stencil("cpu"))
    torch.testing.assert_close(pos[:, :2], xy)
    torch.testing.assert_close(pos[:, 2], a * xy[:, 0] + b * xy[:, 1] + c)
    normal = torch.tensor([-a, -b, 1.0]) / math.sqrt(1 + a * a + b * b)
    torch.testing.assert_close(rotations.quat_rotate(quat, Z.expand(3, 3)), normal.expand(3, 3))
    torch.testing.assert_close(quat.norm(dim=-1), torch.ones(3))


def test_wave_plane_normal_matches_the_sines_derivative():
    wave = WaveTerrain(TerrainConfig(name="wave"), torch.device("cpu"))
    level, column = 5, 0  # top level, shortest wavelength: the steepest strip
    amp, lam = float(wave.amplitudes[level]), float(wave.wavelengths[column])
    k = 2 * math.pi / lam
    origin = wave.origin(torch.tensor([level]), torch.tensor([column]))[0]
    xy = origin + torch.tensor([[0.3, 0.1], [1.1, -0.4], [2.0, 0.7]])  # inside the strip, off the taper
    u = xy[:, 0] + wave.extent[0]
    v = xy[:, 1] + wave.extent[1] - (level * wave.columns + column) * wave.width
    # h = A (1 + (sin k u + sin k v) / 2): slopes A k cos(k u) / 2 and A k cos(k v) / 2
    sx, sy = amp * k * torch.cos(k * u) / 2, amp * k * torch.cos(k * v) / 2
    pos, quat = plane_poses(xy, wave.height_at, stencil("cpu"))
    torch.testing.assert_close(pos[:, 2], amp * (1 + (torch.sin(k * u) + torch.sin(k * v)) / 2))
    normal = torch.stack((-sx, -sy, torch.ones(3)), -1)
    normal = normal / normal.norm(dim=-1, keepdim=True)
    tilt = rotations.quat_rotate(quat, Z.expand(3, 3))
    # central differences of a sine: the slope is off by a factor (k d)^2 / 6 (0.4 % here)
    assert (tilt - normal).abs().max() < 1.1 * float(sx.abs().max()) * (k * FD_STEP) ** 2 / 6
    assert sx.abs().max() > 0.05  # the points do test a slope


def test_unknown_contact_is_refused():
    with pytest.raises(ValueError, match="unknown terrain.contact 'mesh'"):
        validate(TerrainConfig(name="wave", contact="mesh"))


def test_plane_centres_are_mujocos_geom_positions():
    """The planes go under each collision geom's centre: the torch kinematics against mj_kinematics."""
    env = Go2Env(EnvConfig(), TerrainConfig(name="wave"), BackendConfig(name="mujoco", threads=1), 3, seed=1)
    env.reset()
    env.physics.qpos[:, 7:] += torch.linspace(-0.4, 0.4, 12, dtype=torch.float64)  # bend every joint
    env.physics.qpos[:, 3:7] = torch.tensor([0.96, 0.1, -0.2, 0.15], dtype=torch.float64)  # tilt the base
    planes = env.surface_planes
    assert isinstance(planes, SurfacePlanes)
    centres = planes.centres(env.physics.qpos)
    for w in range(3):
        model, data = env.physics.world_data(w)
        mujoco.mj_kinematics(model, data)
        ids = [model.geom(g).id for g in robot.COLLISION_GEOMS]
        torch.testing.assert_close(centres[w], torch.as_tensor(data.geom_xpos[ids], dtype=torch.float32))


def _gait(terrain: TerrainConfig, start, steps: int = 50) -> tuple[Go2Env, list[torch.Tensor], torch.Tensor]:
    """States (base xy relative to the spawn) under a gentle open-loop gait from the state ``start``
    (None: the reset's), and the state it started from."""
    cfg = EnvConfig(
        randomization=RandomizationConfig(enabled=False), reset_noise=0.0, action_scale=[0.25] * 3
    )  # test_backends' gentle gait: the feet land and lift, the base stays up
    env = Go2Env(cfg, terrain, BackendConfig(name="mujoco", threads=1), 1, seed=0)
    td = env.reset()
    spawn = env.physics.qpos[:, :2].clone()
    if start is not None:
        env.physics.qpos.copy_(start)
        env.physics.qpos[:, :2] = spawn
    start = env.physics.qpos.clone()
    states = []
    for i in range(steps):
        ph = 2 * math.pi * 2.0 * i * env.control_dt
        a = torch.zeros(1, 12)
        a[:, 1::3], a[:, 2::3] = 0.8 * math.sin(ph), -0.5 * math.sin(ph)
        td["action"] = a
        td = env.step(td)["next"]
        q = env.physics.qpos.clone()
        q[:, :2] -= spawn
        states.append(
            torch.cat((q, env.physics.sensordata[:, SENSOR_FOOT], env.physics.sensordata[:, 4:13]), -1)
        )
    return env, states, start


def test_feet_on_a_flat_wave_level_move_as_on_flat_ground():
    """Level 0 of the wave terrain is flat: on its surface planes the robot must not tell it from a plane.

    On MuJoCo's heightfield prisms this fails at once (the prisms' side walls push landing feet
    sideways: scripts/wave_contact_check.py reads a contact-force term 20x flat ground's).
    """
    _, flat, start = _gait(TerrainConfig(), None)
    env, wave, _ = _gait(TerrainConfig(name="wave", curriculum=True), start)  # curriculum: level 0
    assert int(env.levels[0]) == 0
    for i, (f, w) in enumerate(zip(flat, wave)):
        assert (f - w).abs().max() < 1e-6, f"step {i}: flat and wave level 0 part by {(f - w).abs().max()}"
    forces = torch.stack([s[0, 19:23] for s in flat])
    assert ((forces[:-1] == 0) & (forces[1:] > 0)).any() and (forces[1:] == 0).any()  # feet land and lift
    assert any(bool(s[0, 23:].any()) for s in flat)  # thighs or calves touch too: the gait sits it down
    assert flat[-1][0, :2].norm() > 0.005  # and the base moves
