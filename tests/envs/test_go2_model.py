"""Facts of the project's Go2 MJCF against go2_facts.md, and the torch kinematics against MuJoCo's."""

import mujoco
import numpy as np
import pytest
import torch

from ampbench.envs.go2 import model as M
from ampbench.envs.go2 import robot


@pytest.fixture(scope="module")
def mj():
    m = M.compile_model(M.build_spec())
    return m, mujoco.MjData(m)


def test_total_mass(mj):
    m, _ = mj
    assert m.body_subtreemass[1] == pytest.approx(6.921 + 4 * (0.678 + 1.152 + 0.241352), abs=1e-6)
    assert m.body_subtreemass[1] == pytest.approx(15.206, abs=0.01)


def test_names_and_actuator_order(mj):
    m, _ = mj
    hinge = [m.joint(i).name for i in range(m.njnt) if m.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE]
    assert tuple(hinge) == robot.JOINT_NAMES
    assert tuple(m.joint(int(m.actuator_trnid[i, 0])).name for i in range(m.nu)) == robot.JOINT_NAMES
    for leg in robot.LEGS:
        for part in ("hip", "thigh", "calf"):
            assert m.body(f"{leg}_{part}").id > 0
    assert all(m.geom(f).type == mujoco.mjtGeom.mjGEOM_SPHERE for f in robot.FOOT_NAMES)


def test_joint_ranges_and_torque_limits(mj):
    m, _ = mj
    ranges = np.array([m.joint(n).range for n in robot.JOINT_NAMES])
    np.testing.assert_allclose(ranges[:, 0], robot.JOINT_LOWER, atol=1e-6)
    np.testing.assert_allclose(ranges[:, 1], robot.JOINT_UPPER, atol=1e-6)
    np.testing.assert_allclose(m.actuator_forcerange[:, 1], robot.TORQUE_LIMIT)
    np.testing.assert_allclose(m.actuator_gainprm[:, 0], robot.KP)
    np.testing.assert_allclose(m.actuator_biasprm[:, 1:3], np.tile([-robot.KP, -robot.KD], (12, 1)))


def test_segment_lengths(mj):
    m, d = mj
    d.qpos[:] = m.qpos0
    d.qpos[7:] = np.random.default_rng(0).uniform(-0.5, 0.5, 12) + np.array([0, 1.0, -1.5] * 4)
    mujoco.mj_kinematics(m, d)
    for leg in robot.LEGS:
        thigh, calf = d.xpos[m.body(f"{leg}_thigh").id], d.xpos[m.body(f"{leg}_calf").id]
        foot = d.geom_xpos[m.geom(f"{leg}_foot").id]
        hip = d.xpos[m.body(f"{leg}_hip").id]
        assert np.linalg.norm(calf - thigh) == pytest.approx(0.213, abs=1e-9)
        assert np.linalg.norm(foot - calf) == pytest.approx(np.hypot(0.213, 0.002), abs=1e-9)
        assert np.linalg.norm(thigh - hip) == pytest.approx(0.0955, abs=1e-9)


def test_home_pose_feet_touch_ground(mj):
    m, d = mj
    d.qpos[:] = m.qpos0
    d.qpos[2] = robot.HOME_BASE_HEIGHT
    d.qpos[7:] = robot.HOME_POSE
    mujoco.mj_forward(m, d)
    z = np.array([d.geom_xpos[m.geom(f).id][2] for f in robot.FOOT_NAMES])
    np.testing.assert_allclose(z, robot.FOOT_RADIUS, atol=1e-3)  # sphere bottoms within 1 mm of the plane
    feet = {m.geom(f).id for f in robot.FOOT_NAMES}
    touching = {int(g) for c in d.contact[: d.ncon] for g in (c.geom1, c.geom2)}
    assert feet <= touching  # all four feet in contact


def test_only_ground_contacts(mj):
    m, _ = mj
    ground = set(M.ground_geom_ids(m))
    touching = {"trunk"} | {f"{leg}_{p}" for leg in robot.LEGS for p in ("thigh_geom", "calf_geom", "foot")}

    def can(i, j):
        return bool(
            (m.geom_contype[i] & m.geom_conaffinity[j]) or (m.geom_contype[j] & m.geom_conaffinity[i])
        )

    robot_geoms = [i for i in range(m.ngeom) if i not in ground]
    assert {m.geom(i).name for i in robot_geoms if can(i, min(ground))} == touching
    assert not any(can(i, j) for i in robot_geoms for j in robot_geoms)  # no self-collision


def test_torch_kinematics_matches_mujoco(mj):
    m, d = mj
    rng = np.random.default_rng(1)
    d.qpos[:] = m.qpos0
    d.qpos[:3] = [0.3, -0.2, 0.4]
    q = rng.normal(size=4)
    d.qpos[3:7] = q / np.linalg.norm(q)
    d.qpos[7:] = robot.DEFAULT_POSE + rng.uniform(-0.4, 0.4, 12)
    mujoco.mj_kinematics(m, d)
    qpos = torch.tensor(d.qpos[None], dtype=torch.float32)
    kin = M.TorchKinematics(m, torch.device("cpu"))
    pos, quat = kin.bodies(qpos)
    np.testing.assert_allclose(pos[0].numpy(), d.xpos[1:], atol=1e-5)
    dots = np.abs((quat[0].numpy() * d.xquat[1:]).sum(-1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-5)
    feet_world = np.stack([d.geom_xpos[m.geom(f).id] for f in robot.FOOT_NAMES])
    np.testing.assert_allclose(kin.feet(pos, quat)[0].numpy(), feet_world, atol=1e-5)
    base_frame = (feet_world - d.xpos[1]) @ d.xmat[1].reshape(3, 3)
    legs = M.LegKinematics(m, torch.device("cpu"))
    np.testing.assert_allclose(legs.feet(qpos[:, 7:])[0].numpy(), base_frame, atol=1e-5)
