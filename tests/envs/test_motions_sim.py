"""Features from a clip agree with MuJoCo replaying the clip on the project's Go2 MJCF."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

from ampbench.envs.features import AMP_LAYOUT
from ampbench.envs.go2 import robot
from ampbench.envs.motions.library import MotionLibrary, load_clip

MJCF = Path(__file__).resolve().parents[2] / "envs" / "go2" / "go2.xml"


def sim_features(model, data, qpos_prev, qpos, qpos_next, dt) -> np.ndarray:
    """AMP features read from MuJoCo: pose qpos, velocities by MuJoCo's own differencing of poses."""
    qvel = np.zeros(model.nv)
    mujoco.mj_differentiatePos(model, qvel, 2 * dt, qpos_prev, qpos_next)
    data.qpos[:] = qpos
    data.qvel[:] = qvel
    mujoco.mj_forward(model, data)
    base = model.body("base").id
    vel = np.zeros(6)  # [angular, linear], base frame
    # XBODY: the body frame (mjOBJ_BODY would be its inertial frame at the centre of mass)
    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, base, vel, 1)
    R = data.xmat[base].reshape(3, 3)
    feet = [R.T @ (data.geom(f"{leg}_foot").xpos - data.xpos[base]) for leg in robot.LEGS]
    qadr = [model.joint(n).qposadr[0] for n in robot.JOINT_NAMES]
    vadr = [model.joint(n).dofadr[0] for n in robot.JOINT_NAMES]
    return np.concatenate(
        ([data.xpos[base][2]], vel[3:], vel[:3], data.qpos[qadr], data.qvel[vadr], np.concatenate(feet))
    )


@pytest.mark.parametrize("name", ["walk", "trot"])
def test_clip_features_match_mujoco_replay(name):
    if not MJCF.is_file():
        pytest.fail(f"{MJCF} missing: the replay check needs the project's MJCF")
    model = mujoco.MjModel.from_xml_path(str(MJCF))
    data = mujoco.MjData(model)
    clip = load_clip(name)
    lib = MotionLibrary([clip], [1.0], "cpu", robot.CONTROL_DT)
    qadr = [model.joint(n).qposadr[0] for n in robot.JOINT_NAMES]
    root = model.joint("root").qposadr[0]

    def qpos_of(i):
        q = np.zeros(model.nq)
        q[root : root + 3], q[root + 3 : root + 7], q[qadr] = (
            clip.root_pos[i],
            clip.root_quat[i],
            clip.joint_pos[i],
        )
        return q

    frames = np.arange(1, clip.num_frames - 1)
    st = lib.state_at(
        torch.zeros(len(frames), dtype=torch.long), torch.as_tensor(frames * clip.dt, dtype=torch.float32)
    )
    ours = lib.features(st).double().numpy()
    sl = AMP_LAYOUT.slices()
    # float32 library vs float64 MuJoCo; angular rates differ at O(w^2 dt) because MuJoCo
    # expresses the central difference in the earlier frame's body axes
    tol = {
        "base_height": 1e-6,
        "base_lin_vel": 1e-6,
        "base_ang_vel": 2e-4,
        "joint_pos": 2e-6,
        "joint_vel": 5e-5,
        "foot_pos": 1e-6,
    }
    for k, i in enumerate(frames):
        sim = sim_features(model, data, qpos_of(i - 1), qpos_of(i), qpos_of(i + 1), clip.dt)
        for block, atol in tol.items():
            np.testing.assert_allclose(
                ours[k, sl[block]], sim[sl[block]], atol=atol, err_msg=f"{block} frame {i}"
            )
