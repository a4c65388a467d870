"""Retargeting: round trip from known joint curves, analytic velocities, scale and height rules."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ampbench.envs.go2 import robot
from ampbench.envs.motions.clip import KeypointClip
from ampbench.envs.motions.kinematics import forward_kinematics
from ampbench.envs.motions.retarget import RetargetConfig, base_velocities, retarget

N, DT = 55, 0.021
PERIOD = (N - 1) * DT
W = 2 * np.pi / PERIOD
T = np.arange(N) * DT
SHIFT = np.array([0, 13, 27, 40])  # per-leg phase shift in whole frames
DOG_HIPS = np.array([[0.25, 0.08, 0.01], [0.25, -0.08, 0.01], [-0.26, 0.08, -0.02], [-0.26, -0.08, -0.02]])
S = np.array([1.0 / 1.7, 1.0 / 1.5, 1.0 / 1.6])  # dog -> Go2 (the dog is larger)
B = np.stack([np.zeros(4), robot.LEG_SIDE * robot.HIP_TO_THIGH_Y, np.zeros(4)], -1)


def joint_curves() -> np.ndarray:
    """Sine joint curves [N, 4, 3]: one shape for every leg, shifted by whole frames (hips mirrored)."""
    tl = (np.arange(N)[:, None] + SHIFT[None]) * DT
    q1 = robot.LEG_SIDE * 0.15 * np.sin(W * tl)
    q2 = 0.8 + 0.35 * np.sin(W * tl + 0.4)
    q3 = -1.5 + 0.3 * np.cos(W * tl)
    return np.stack((q1, q2, q3), -1)


def joint_curve_derivatives() -> tuple[np.ndarray, np.ndarray]:
    """Analytic derivatives and what central differences of the sampled sines give exactly."""
    tl = (np.arange(N)[:, None] + SHIFT[None]) * DT
    d = np.stack(
        (
            robot.LEG_SIDE * 0.15 * W * np.cos(W * tl),
            0.35 * W * np.cos(W * tl + 0.4),
            -0.3 * W * np.sin(W * tl),
        ),
        -1,
    )
    return d, d * np.sin(W * DT) / (W * DT)


def go2_root(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Go2 root positions (lowest foot at FOOT_RADIUS) and yaw-only orientations."""
    yaw = 0.2 * np.sin(W * T)
    quat = Rotation.from_euler("z", yaw[:, None]).as_quat(scalar_first=True)
    z = robot.FOOT_RADIUS - forward_kinematics(q)[..., 2].min()
    pos = np.stack((0.5 * T, 0.05 * np.sin(W * T), np.full(N, z)), -1)
    return pos, quat


def dog_clip(q: np.ndarray, root_pos: np.ndarray, root_quat: np.ndarray) -> KeypointClip:
    """Keypoint clip whose retargeting with scale S and the default foot offsets is (q, root_pos)."""
    R = Rotation.from_quat(root_quat, scalar_first=True)
    rel = (forward_kinematics(q) - robot.HIP_OFFSET - B) / S  # paw - hip, dog root frame
    root = root_pos / S
    hips = root[:, None] + np.stack([R.apply(DOG_HIPS[leg]) for leg in range(4)], 1)
    paws = hips + np.stack([R.apply(rel[:, leg]) for leg in range(4)], 1)
    knees = 0.5 * (hips + paws) + np.array([0.05, 0.0, 0.0])
    return KeypointClip(
        fps=1 / DT,
        root_pos=root,
        root_quat=root_quat,
        keypoints=np.stack((hips, knees, paws), 2),
        loop=True,
        source="test",
    )


@pytest.fixture(scope="module")
def round_trip():
    q = joint_curves()
    pos, quat = go2_root(q)
    clip = retarget(dog_clip(q, pos, quat), RetargetConfig(scale=list(S)), "rt")
    return q, pos, quat, clip


def test_round_trip_recovers_joint_curves(round_trip):
    q, pos, quat, clip = round_trip
    assert not clip.ik_clamped.any()
    np.testing.assert_allclose(clip.joint_pos, q.reshape(N, 12), atol=1e-9)
    np.testing.assert_allclose(clip.foot_pos, forward_kinematics(q), atol=1e-9)
    np.testing.assert_allclose(clip.root_pos, pos, atol=1e-9)
    np.testing.assert_allclose(clip.root_quat, quat, atol=1e-12)
    assert clip.num_frames == N and clip.loop and np.isclose(clip.duration, 1.134)


def test_joint_velocities_match_analytic_derivatives(round_trip):
    _, _, _, clip = round_trip
    exact, discrete = joint_curve_derivatives()
    np.testing.assert_allclose(clip.joint_vel, discrete.reshape(N, 12), atol=1e-8)
    # central differences at 0.021 s lose 1 - sinc(w dt) ~ 0.2 % of the amplitude
    bound = np.abs(exact).max() * (1 - np.sin(W * DT) / (W * DT)) + 1e-8
    assert np.abs(clip.joint_vel - exact.reshape(N, 12)).max() <= bound
    assert bound < 0.02


def test_base_velocities_yaw_clip(round_trip):
    _, _, quat, clip = round_trip
    yaw = 0.2 * np.sin(W * T)
    k = np.sin(W * DT) / (W * DT)  # exact factor of central differences of sines
    v_world = np.stack((np.full(N, 0.5), 0.05 * W * np.cos(W * T) * k, np.zeros(N)), -1)
    v_base = np.stack(
        (
            np.cos(yaw) * v_world[:, 0] + np.sin(yaw) * v_world[:, 1],
            -np.sin(yaw) * v_world[:, 0] + np.cos(yaw) * v_world[:, 1],
            v_world[:, 2],
        ),
        -1,
    )
    np.testing.assert_allclose(clip.base_lin_vel, v_base, atol=1e-9)
    np.testing.assert_allclose(clip.base_ang_vel[:, 2], 0.2 * W * np.cos(W * T) * k, atol=1e-9)
    np.testing.assert_allclose(clip.base_ang_vel[:, :2], 0.0, atol=1e-12)
    assert np.isclose(clip.mean_forward_speed, clip.base_lin_vel[:-1, 0].mean())


def test_base_angular_velocity_roll_pitch_in_base_frame():
    roll, pitch = 0.1 * np.sin(W * T), 0.15 * np.sin(2 * W * T)
    droll, dpitch = 0.1 * W * np.cos(W * T), 0.3 * W * np.cos(2 * W * T)
    quat = Rotation.from_euler("xyz", np.stack((roll, pitch, np.zeros(N)), -1)).as_quat(scalar_first=True)
    _, w = base_velocities(np.zeros((N, 3)), quat, DT, loop=True)
    # extrinsic x then y: R = Ry(pitch) Rx(roll); world rate = dpitch e_y + droll Ry e_x
    expected = []
    for i in range(N):
        cp, sp = np.cos(pitch[i]), np.sin(pitch[i])
        Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
        cr, sr = np.cos(roll[i]), np.sin(roll[i])
        Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
        w_world = dpitch[i] * np.array([0, 1, 0]) + droll[i] * (Ry @ np.array([1, 0, 0]))
        expected.append((Ry @ Rx).T @ w_world)
    np.testing.assert_allclose(w, np.array(expected), atol=0.01 * np.abs(expected).max())


def test_standing_clip_auto_scale_and_height():
    """Uniform auto scale maps the dog's mean paw depth to stance_depth; feet rest on the ground."""
    n = 5
    hips = np.tile(DOG_HIPS + [0, 0, 0.5], (n, 1, 1))
    paws = hips.copy()
    paws[..., 2] = 0.03  # paw marker 3 cm above the floor
    clip = KeypointClip(
        fps=30,
        root_pos=np.tile([0, 0, 0.5], (n, 1)),
        root_quat=np.tile([1.0, 0, 0, 0], (n, 1)),
        keypoints=np.stack((hips, 0.5 * (hips + paws), paws), 2),
        source="stand",
    )
    out = retarget(clip, RetargetConfig(stance_depth=0.28), "stand")
    # the Go2's hips share one height, so every planted foot ends 0.28 m below them
    np.testing.assert_allclose(out.foot_pos[..., 2], -0.28, atol=1e-9)
    np.testing.assert_allclose(out.root_pos[:, 2], 0.28 + robot.FOOT_RADIUS, atol=1e-9)
    feet_z = out.root_pos[:, None, 2] + out.foot_pos[..., 2]
    np.testing.assert_allclose(feet_z, robot.FOOT_RADIUS, atol=1e-9)
    np.testing.assert_allclose(
        out.foot_pos[..., 1], np.tile(robot.HIP_OFFSET[:, 1] + B[:, 1], (n, 1)), atol=1e-9
    )
    assert out.foot_contact.all() and not out.ik_clamped.any()
    np.testing.assert_allclose(out.base_lin_vel, 0.0, atol=1e-12)


def test_unreachable_mocap_is_clamped_and_counted():
    q = joint_curves()
    pos, quat = go2_root(q)
    clip = dog_clip(q, pos, quat)
    out = retarget(clip, RetargetConfig(scale=list(S * 2.5)), "long")  # legs 2.5x too long
    assert out.ik_clamped.sum() > 0
    assert np.all(out.joint_pos >= robot.JOINT_LOWER) and np.all(out.joint_pos <= robot.JOINT_UPPER)


def test_bad_retarget_config_names_the_problem():
    q = joint_curves()
    clip = dog_clip(q, *go2_root(q))
    with pytest.raises(ValueError, match="test: retarget scale"):
        retarget(clip, RetargetConfig(scale=[1.0, -1.0, 1.0]), "x")
    with pytest.raises(ValueError, match="test: retarget foot_offset"):
        retarget(clip, RetargetConfig(foot_offset=[[0, 0, 0]]), "x")
