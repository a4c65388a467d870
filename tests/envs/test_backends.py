"""Backends: MuJoCo C rollout against plain mj_step, per-world parameters, selection, MJWarp parity."""

import math
import os

import mujoco
import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from ampbench.envs.backends.base import make_backend, resolve_backend_name
from ampbench.envs.backends.mujoco_cpu import MujocoBackend, clear_profiling_timer
from ampbench.envs.config import BackendConfig, EnvConfig, RandomizationConfig, TerrainConfig
from ampbench.envs.go2 import model as M
from ampbench.envs.go2 import robot
from ampbench.envs.go2_env import Go2Env
from ampbench.envs.go2_setup import build_scene

os.environ.setdefault("WARP_CACHE_PATH", os.path.join(os.path.dirname(__file__), "..", "..", ".warp_cache"))


@pytest.fixture(scope="module")
def model():
    return M.compile_model(M.build_spec())


def _reference(model, ctrl, nsub, edit=None):
    """qpos after nsub plain mj_step calls from the home keyframe on a fresh MjData."""
    m = model
    if edit is not None:
        m = M.compile_model(M.build_spec())
        edit(m)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.ctrl[:] = ctrl
    for _ in range(nsub):
        mujoco.mj_step(m, d)
    return d.qpos.copy(), d.sensordata.copy()


def test_rollout_matches_mj_step(model):
    be = MujocoBackend(model, 3, nsub=6, threads=2)
    ctrl = np.tile(robot.HOME_POSE, (3, 1)) + np.array([[0.0], [0.2], [-0.3]])
    be.ctrl[:] = torch.from_numpy(ctrl)
    be.step()
    for i in range(3):
        qpos, sensor = _reference(model, ctrl[i], 6)
        np.testing.assert_allclose(be.qpos[i].numpy(), qpos, atol=1e-12)
        np.testing.assert_allclose(be.sensordata[i].numpy(), sensor, atol=1e-9)
    assert be.sensordata[0, M.SENSOR_FOOT].min() > 5.0  # standing at home: every foot carries load
    be.close()


@pytest.mark.parametrize("terrain", ["flat", "wave"])
def test_rollout_without_islands_matches_the_default_model_to_the_bit(terrain):
    """The backend runs its own copy without island discovery: the same states as MuJoCo's default, falls
    and wave contacts included, and the caller's model keeps its flags."""
    model, _ = build_scene(TerrainConfig(name=terrain), BackendConfig(), torch.device("cpu"))
    be = MujocoBackend(model, 2, nsub=6, threads=2)
    assert not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_ISLAND
    assert be.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_ISLAND
    datas = [mujoco.MjData(model) for _ in range(2)]
    for d in datas:
        mujoco.mj_resetDataKeyframe(model, d, 0)
    rng = np.random.default_rng(0)
    for _ in range(150):  # random targets of this size fell the robot (asserted below)
        ctrl = robot.HOME_POSE + 0.8 * rng.uniform(-1.0, 1.0, (2, robot.NUM_JOINTS))
        be.ctrl[:] = torch.from_numpy(ctrl)
        be.step()
        for i, d in enumerate(datas):
            d.ctrl[:] = ctrl[i]
            d.qacc_warmstart[:] = 0.0  # rollout starts each call's solver cold
            mujoco.mj_step(model, d, 6)
            np.testing.assert_array_equal(be.qpos[i].numpy(), d.qpos)
            np.testing.assert_array_equal(be.qvel[i].numpy(), d.qvel)
    assert min(d.qpos[2] for d in datas) < 0.2  # fallen: contacts beyond the feet were solved
    be.close()


def test_backend_clears_the_profiling_timer_and_keeps_the_physics(model):
    ctrl = robot.HOME_POSE + 0.2
    mujoco.set_mjcb_time(None)  # the bindings' default: a timer that fills MjData.timer
    d_timed = mujoco.MjData(model)
    qpos_timed, sensor_timed = _reference(model, ctrl, 6)
    mujoco.mj_step(model, d_timed)
    assert d_timed.timer[mujoco.mjtTimer.mjTIMER_STEP].duration > 0.0
    MujocoBackend(model, 1, nsub=6, threads=1).close()  # clears it for the process
    d = mujoco.MjData(model)
    mujoco.mj_step(model, d)
    assert d.timer[mujoco.mjtTimer.mjTIMER_STEP].duration == 0.0
    qpos, sensor = _reference(model, ctrl, 6)
    np.testing.assert_array_equal(qpos, qpos_timed)  # the timer only ever filled MjData.timer
    np.testing.assert_array_equal(sensor, sensor_timed)
    assert clear_profiling_timer()


def test_world_params_match_an_edited_model(model):
    be = MujocoBackend(model, 2, nsub=6, threads=1)
    be.set_world_params(
        torch.tensor([1]), torch.tensor([robot.BASE_MASS + 0.8]), torch.tensor([1.1]), torch.tensor([0.3])
    )
    ctrl = robot.HOME_POSE + 0.3
    be.ctrl[:] = torch.from_numpy(np.tile(ctrl, (2, 1)))
    be.step()

    def edit(m):
        m.body_mass[1] += 0.8
        m.actuator_gainprm[:, 0] *= 1.1
        m.actuator_biasprm[:, 1:3] *= 1.1
        m.geom_friction[M.ground_geom_ids(m), 0] = 0.3

    np.testing.assert_allclose(be.qpos[0].numpy(), _reference(model, ctrl, 6)[0], atol=1e-12)
    np.testing.assert_allclose(be.qpos[1].numpy(), _reference(model, ctrl, 6, edit)[0], atol=1e-12)
    assert not np.allclose(be.qpos[0].numpy(), be.qpos[1].numpy(), atol=1e-6)
    be.close()


def _assert_same_world_fields(a, b):
    """Every world's randomised model fields equal between backends ``a`` and ``b``, bit for bit."""
    for i, (ma, mb) in enumerate(zip(a._models, b._models, strict=True)):
        for field in ("body_mass", "actuator_gainprm", "actuator_biasprm", "geom_friction"):
            np.testing.assert_array_equal(getattr(ma, field), getattr(mb, field), err_msg=f"{field} {i}")


@pytest.mark.parametrize("per_joint", [False, True])
def test_masked_world_params_write_the_flagged_worlds_only(model, per_joint):
    """The host-side masked writes (numpy rows) give set_world_params' fields, and touch no other world."""
    masked, listed = (MujocoBackend(model, 4, nsub=6, threads=1) for _ in range(2))
    mass = robot.BASE_MASS + torch.tensor([0.1, 0.2, 0.3, 0.4])
    gains = torch.tensor([0.9, 1.0, 1.1, 1.2])
    if per_joint:  # [N, 2, nu]: Kp and Kd factors per joint (env.randomization.kp_factor / kd_factor)
        gains = gains[:, None, None] * torch.linspace(0.8, 1.2, 2 * model.nu).reshape(1, 2, model.nu)
    friction = torch.tensor([0.5, 0.6, 0.7, 0.8])
    masked.set_world_params_masked(torch.tensor([False, True, False, True]), mass, gains, friction)
    ids = torch.tensor([1, 3])
    listed.set_world_params(ids, mass[ids], gains[ids], friction[ids])
    _assert_same_world_fields(masked, listed)
    np.testing.assert_array_equal(masked._models[0].body_mass, model.body_mass)  # not flagged: nominal
    assert masked._models[3].body_mass[1] == pytest.approx(robot.BASE_MASS + 0.4)
    masked.close()
    listed.close()


def test_staged_world_params_are_set_world_params_in_the_flagged_worlds(model):
    """Staged in torch for every world (the reset's compiled writes), applied on the host to the
    flagged worlds: the same fields as set_world_params bit for bit; the other worlds stay nominal."""
    staged, listed = (MujocoBackend(model, 4, nsub=6, threads=1) for _ in range(2))
    mass = robot.BASE_MASS + torch.tensor([0.1, 0.2, 0.3, 0.4])
    gains, friction = torch.tensor([0.9, 1.0, 1.1, 1.2]), torch.tensor([0.5, 0.6, 0.7, 0.8])
    staged.stage_world_params(mass, gains, friction)
    staged.apply_staged_params(torch.tensor([False, True, False, True]))
    ids = torch.tensor([1, 3])
    listed.set_world_params(ids, mass[ids], gains[ids], friction[ids])
    _assert_same_world_fields(staged, listed)
    np.testing.assert_array_equal(staged._models[2].actuator_gainprm, model.actuator_gainprm)
    assert staged._models[1].actuator_biasprm[0, 1] == pytest.approx(1.0 * model.actuator_biasprm[0, 1])
    assert staged._models[3].actuator_gainprm[5, 0] == pytest.approx(1.2 * model.actuator_gainprm[5, 0])
    staged.close()
    listed.close()


def test_diverged_world_is_flagged(model):
    be = MujocoBackend(model, 2, nsub=6, threads=1)
    be.qvel[1, 6] = float("nan")
    be.step()
    assert be.diverged.tolist() == [False, True]
    be.close()


def test_backend_selection(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_backend_name(BackendConfig(name="auto")) == "mujoco"
    with pytest.raises(ValueError, match="needs CUDA"):
        make_backend(BackendConfig(name="mjwarp"), M.compile_model(M.build_spec()), 2, 6)
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert resolve_backend_name(BackendConfig(name="auto")) == "mjwarp"
    with pytest.raises(ValueError, match="unknown backend 'bullet'"):
        resolve_backend_name(BackendConfig(name="bullet"))
    with pytest.raises(ValueError, match="num_envs must be positive"):
        MujocoBackend(M.compile_model(M.build_spec()), 0, 6)


def _open_loop(backend, terrain, seconds=1.0, device="cpu"):
    """Base positions, joint angles after the same smooth open-loop actions from the same standing state."""
    # a gentle gait (0.2 rad thigh swing): parity is measured where contacts stay regular
    cfg = EnvConfig(
        randomization=RandomizationConfig(enabled=False), reset_noise=0.0, action_scale=[0.25] * 3
    )
    env = Go2Env(
        cfg,
        TerrainConfig(name=terrain, tile_size=4.0, spawn_jitter=0.0),
        BackendConfig(name=backend, device="cpu" if device == "cpu" else "auto", threads=1),
        2,
        device=device,
        seed=3,
    )
    if terrain == "wave":  # the same strip whatever the device's random stream draws
        env.set_terrain_cell(3, 0)
    td = env.reset()
    for i in range(int(round(seconds / env.control_dt))):
        ph = 2 * math.pi * 2.0 * i * env.control_dt
        a = torch.zeros(2, 12, device=device)
        a[:, 1::3], a[:, 2::3] = 0.8 * math.sin(ph), -0.5 * math.sin(ph)
        td["action"] = a
        _, td = env.step_and_maybe_reset(td)
    s = env.inspect()
    return s["base_pos"].cpu(), s["joint_pos"].cpu()


def test_parity_mujoco_vs_mjwarp_cpu_flat():
    pytest.importorskip("mujoco_warp")
    p0, q0 = _open_loop("mujoco", "flat")
    p1, q1 = _open_loop("mjwarp", "flat")
    assert (p0 - p1).abs().max() < 2e-3
    assert (q0 - q1).abs().max() < 0.01


@pytest.mark.slow
def test_parity_mujoco_vs_mjwarp_cpu_wave():
    """On one wave strip (level 3): the foot planes' mocap poses reach both backends alike."""
    pytest.importorskip("mujoco_warp")
    p0, q0 = _open_loop("mujoco", "wave")
    p1, q1 = _open_loop("mjwarp", "wave")
    assert (p0 - p1).abs().max() < 2e-3
    assert (q0 - q1).abs().max() < 0.01


def test_check_env_specs_mjwarp_cpu():
    pytest.importorskip("mujoco_warp")
    env = Go2Env(EnvConfig(), TerrainConfig(), BackendConfig(name="mjwarp", device="cpu"), 2, seed=0)
    check_env_specs(env)
    assert env.physics.device_name.startswith("cpu")
    env.reset()
    ph, r = env.physics, env.rand
    torch.testing.assert_close(ph._mass[:, 1], robot.BASE_MASS + r["added_base_mass"])
    torch.testing.assert_close(ph._gain[:, 0, 0], robot.KP * r["pd_gain_factor"])
    torch.testing.assert_close(ph._bias[:, 2, 2], -robot.KD * r["pd_gain_factor"])
    torch.testing.assert_close(ph._friction[:, 0, 0], r["friction"])
    assert r["friction"][0] != r["friction"][1]


cuda = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")


def _rollout_cuda(cuda_graph, steps=15):
    env = Go2Env(
        EnvConfig(),
        TerrainConfig(),
        BackendConfig(name="mjwarp", cuda_graph=cuda_graph),
        64,
        device="cuda",
        seed=5,
    )
    td = env.reset()
    gen = torch.Generator(device="cuda").manual_seed(0)
    outs = []
    for _ in range(steps):
        td["action"] = 0.3 * (torch.rand(64, 12, device="cuda", generator=gen) * 2 - 1)
        full, td = env.step_and_maybe_reset(td)
        outs.append(full["next"].select("observation", "reward", "done"))
    if cuda_graph:
        assert env._step_graph.graph is not None and env.physics._graph is not None  # really captured
    return outs


@pytest.mark.gpu
@cuda
def test_cuda_graph_step_matches_eager():
    a, b = _rollout_cuda(True), _rollout_cuda(False)
    for x, y in zip(a, b):  # every step's output kept (graph outputs are cloned, not aliased)
        torch.testing.assert_close(x["observation"], y["observation"], atol=1e-3, rtol=1e-3)
        torch.testing.assert_close(x["reward"], y["reward"], atol=1e-3, rtol=1e-3)
    assert not torch.equal(a[0]["observation"], a[-1]["observation"])


@pytest.mark.gpu
@cuda
def test_check_env_specs_mjwarp_cuda():
    env = Go2Env(
        EnvConfig(),
        TerrainConfig(name="wave", in_observation=True),
        BackendConfig(name="mjwarp"),
        8,
        device="cuda",
        seed=0,
    )
    check_env_specs(env)
    with pytest.raises(ValueError, match="NaN"):
        td = env.reset()
        td["action"] = torch.full((8, 12), float("nan"), device="cuda")
        env.step(td)


@pytest.mark.gpu
@cuda
def test_mjwarp_cuda_reports_its_own_memory_pool_peak():
    """The packing check adds it to torch's peak (commands/study_slots.footprint): more worlds, more."""
    peaks = []
    for n in (64, 1024):
        env = Go2Env(EnvConfig(), TerrainConfig(name="wave"), BackendConfig(name="mjwarp"), n, device="cuda")
        peaks.append(env.physics.peak_memory_bytes())
        del env
    assert peaks[0] is not None and 0 < peaks[0] < peaks[1]


@pytest.mark.gpu
@cuda
# wave: the foot planes' mocap poses on the card (float32 there, float64 in MuJoCo C)
@pytest.mark.parametrize("terrain, tol", [("flat", 2e-3), ("wave", 2e-3)])
def test_parity_mujoco_vs_mjwarp_cuda(terrain, tol):
    p0, q0 = _open_loop("mujoco", terrain)
    p1, q1 = _open_loop("mjwarp", terrain, device="cuda")
    assert (p0 - p1).abs().max() < tol
    assert (q0 - q1).abs().max() < 0.01


@pytest.mark.gpu
@cuda
def test_cuda_graph_partial_reset():
    env = Go2Env(
        EnvConfig(),
        TerrainConfig(name="wave", curriculum=True),
        BackendConfig(name="mjwarp"),
        8,
        device="cuda",
        seed=1,
    )
    td = env.reset()
    td["action"] = torch.full((8, 12), 0.2, device="cuda")
    for _ in range(3):
        env.step(td)
    from tensordict import TensorDict

    for flagged in (1, 5):  # first partial reset captures the graph, the second replays it
        qpos, steps = env.physics.qpos.clone(), env.episode_steps.clone()
        mask = torch.zeros(8, 1, dtype=torch.bool, device="cuda")
        mask[flagged] = True
        # the env's own reset output: TorchRL's reset() pads the rows of worlds that were not reset
        # with zeros when its input holds no observation to keep
        out = env._reset(TensorDict({"_reset": mask}, batch_size=[8], device="cuda"))
        keep = torch.arange(8, device="cuda") != flagged
        assert torch.equal(env.physics.qpos[keep], qpos[keep])
        assert not torch.equal(env.physics.qpos[flagged], qpos[flagged])
        assert int(env.episode_steps[flagged]) == 0 and torch.equal(env.episode_steps[keep], steps[keep])
        obs, amp = env._observe(env._read_state())
        torch.testing.assert_close(out["observation"], obs)
        torch.testing.assert_close(out["amp_obs"], amp)
    assert env._reset_graph.graph is not None
