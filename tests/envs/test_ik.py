"""Go2 leg kinematics: analytic IK round trip, limits and clamping, FK against MuJoCo's own FK."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from ampbench.envs.go2 import robot
from ampbench.envs.motions.kinematics import LOWER, UPPER, forward_kinematics, inverse_kinematics, leg_points

MJCF = Path(__file__).resolve().parents[2] / "envs" / "go2" / "go2.xml"


def _workspace_grid() -> np.ndarray:
    """Foot targets [M, 4, 3] (base frame) on a box grid below each hip, kept where reachable."""
    xs = np.linspace(-0.25, 0.25, 11)
    ys = np.linspace(-0.08, 0.08, 5)
    zs = np.linspace(-0.38, -0.15, 9)
    g = np.stack(np.meshgrid(xs, ys, zs, indexing="ij"), -1).reshape(-1, 3)
    # lateral offset of each leg's thigh, so the grid is centred under the thigh joints
    per_leg = (
        robot.HIP_OFFSET[None]
        + g[:, None, :]
        + np.stack([np.zeros(4), robot.LEG_SIDE * robot.HIP_TO_THIGH_Y, np.zeros(4)], -1)[None]
    )
    return per_leg


def test_ik_round_trip_over_workspace_grid():
    targets = _workspace_grid()
    ik = inverse_kinematics(targets)
    reach = ~ik.clamped
    assert reach.mean() > 0.8  # most of the box is reachable within the joint limits
    err = np.linalg.norm(forward_kinematics(ik.q) - targets, axis=-1)
    assert err[reach].max() <= 1e-5
    assert np.all(ik.q >= LOWER - 1e-12) and np.all(ik.q <= UPPER + 1e-12)


def test_ik_recovers_joint_angles_of_fk():
    rng = np.random.default_rng(1)
    # working posture: foot below the hip, knee bent backwards, within the ranges
    q = np.stack(
        [
            rng.uniform(-0.6, 0.6, (500, 4)),
            rng.uniform(-0.5, 1.8, (500, 4)),
            rng.uniform(-2.6, -0.9, (500, 4)),
        ],
        -1,
    )
    ik = inverse_kinematics(forward_kinematics(q))
    below = leg_points(q)["foot"][..., 2] < -0.05
    np.testing.assert_allclose(ik.q[below], q[below], atol=1e-9)
    assert not ik.clamped[below].any()


def test_unreachable_targets_are_clamped_and_counted():
    targets = forward_kinematics(robot.HOME_POSE.reshape(4, 3))[None].repeat(3, 0)
    targets[1, 0] = robot.HIP_OFFSET[0] + [0.0, robot.HIP_TO_THIGH_Y, -0.9]  # far below: too long
    targets[2, 3] = robot.HIP_OFFSET[3] + [0.0, -robot.HIP_TO_THIGH_Y, -0.01]  # at the hip: too short
    ik = inverse_kinematics(targets)
    assert ik.clamped.sum() == 2 and ik.clamped[1, 0] and ik.clamped[2, 3]
    assert ik.unreachable[1, 0] and ik.limited[2, 3].any()
    assert np.all(ik.q >= LOWER) and np.all(ik.q <= UPPER)
    # the over-long leg is stretched as far as its knee allows, pointing at the target
    np.testing.assert_allclose(ik.q[1, 0, 2], UPPER[0, 2])
    foot = forward_kinematics(ik.q)[1, 0] - robot.HIP_OFFSET[0]
    assert abs(foot[0]) < 1e-9 and foot[2] < -0.38


def test_home_pose_foot_position_by_hand():
    foot = forward_kinematics(robot.HOME_POSE.reshape(4, 3))
    # thigh 0.9, calf -1.8: calf at -0.9 from vertical; the foot's x offset -0.002 turns with it
    z = -0.213 * np.cos(0.9) - 0.213 * np.cos(-0.9) + 0.002 * np.sin(-0.9)
    x = -0.213 * np.sin(0.9) - 0.213 * np.sin(-0.9) - 0.002 * np.cos(-0.9)
    np.testing.assert_allclose(foot[:, 2], z, atol=1e-12)
    np.testing.assert_allclose(foot[:, 0] - robot.HIP_OFFSET[:, 0], x, atol=1e-12)
    np.testing.assert_allclose(foot[:, 1], robot.HIP_OFFSET[:, 1] + robot.LEG_SIDE * 0.0955, atol=1e-12)
    assert abs(-z - 0.2664) < 1e-4  # go2_facts: foot centre 0.2664 below the base


@pytest.fixture(scope="module")
def mj():
    if not MJCF.is_file():
        pytest.fail(f"{MJCF} missing: the FK check needs the project's MJCF")
    model = mujoco.MjModel.from_xml_path(str(MJCF))
    return model, mujoco.MjData(model)


def test_fk_matches_mujoco(mj):
    model, data = mj
    rng = np.random.default_rng(2)
    adr = [model.joint(n).qposadr[0] for n in robot.JOINT_NAMES]
    for _ in range(50):
        q = rng.uniform(LOWER, UPPER)
        data.qpos[:] = 0.0
        data.qpos[3] = 1.0  # base at the origin, identity orientation
        data.qpos[adr] = q.reshape(-1)
        mujoco.mj_kinematics(model, data)
        pts = leg_points(q)
        for leg, name in enumerate(robot.LEGS):
            np.testing.assert_allclose(pts["hip"][leg], data.body(f"{name}_hip").xpos, atol=1e-9)
            np.testing.assert_allclose(pts["thigh"][leg], data.body(f"{name}_thigh").xpos, atol=1e-9)
            np.testing.assert_allclose(pts["knee"][leg], data.body(f"{name}_calf").xpos, atol=1e-9)
            np.testing.assert_allclose(pts["foot"][leg], data.geom(f"{name}_foot").xpos, atol=1e-9)
