"""MotionLibrary: interpolation vs numpy/scipy, loop seam, sampling, AMP pairs, expert buffer."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation, Slerp

from ampbench.envs.features import AMP_LAYOUT
from ampbench.envs.go2 import robot
from ampbench.envs.motions.clip import MotionClip
from ampbench.envs.motions.library import ExpertBuffer, MotionLibrary, load_clip

DT = robot.CONTROL_DT


@pytest.fixture(scope="module")
def lib():
    return MotionLibrary.from_names(["walk", "trot"], [1.0, 1.0], "cpu", DT)


@pytest.fixture(scope="module")
def clips():
    return [load_clip("walk"), load_clip("trot")]


def _interp_periodic(clip: MotionClip, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """numpy reference: periodic linear interpolation of per-frame values x [T, D]."""
    xp = np.arange(clip.num_frames - 1) * clip.dt
    return np.stack([np.interp(t, xp, x[:-1, k], period=clip.duration) for k in range(x.shape[1])], -1)


@pytest.mark.parametrize("c", [0, 1])
def test_interpolation_matches_numpy(lib, clips, c):
    clip = clips[c]
    t = np.random.default_rng(c).uniform(0, 3 * clip.duration, 400)
    st = lib.state_at(torch.full((400,), c), torch.as_tensor(t, dtype=torch.float32))
    for name, x in (
        ("joint_pos", clip.joint_pos),
        ("joint_vel", clip.joint_vel),
        ("foot_pos", clip.foot_pos.reshape(-1, 12)),
        ("base_lin_vel", clip.base_lin_vel),
        ("base_ang_vel", clip.base_ang_vel),
    ):
        np.testing.assert_allclose(
            getattr(st, name).numpy(), _interp_periodic(clip, t, x), atol=2e-4, err_msg=name
        )
    advance = clip.root_pos[-1] - clip.root_pos[0]
    u = t % clip.duration
    xp = np.arange(clip.num_frames) * clip.dt  # all frames: the root drifts, no wrap inside a cycle
    expected_root = np.stack([np.interp(u, xp, clip.root_pos[:, k]) for k in range(3)], -1)
    expected_root += np.floor(t / clip.duration)[:, None] * advance
    np.testing.assert_allclose(st.root_pos.numpy(), expected_root, atol=2e-4)
    np.testing.assert_allclose(st.phase.numpy(), (t % clip.duration) / clip.duration, atol=1e-4)


def test_orientation_slerp_matches_scipy(lib, clips):
    clip = clips[0]
    frames = np.arange(clip.num_frames) * clip.dt
    ref = Slerp(frames, Rotation.from_quat(clip.root_quat, scalar_first=True))
    t = np.random.default_rng(3).uniform(0, clip.duration, 300)
    q = lib.state_at(
        torch.zeros(300, dtype=torch.long), torch.as_tensor(t, dtype=torch.float32)
    ).root_quat.numpy()
    expected = ref(t).as_quat(scalar_first=True)
    sign = np.sign((q * expected).sum(-1, keepdims=True))
    np.testing.assert_allclose(q * sign, expected, atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-6)


@pytest.mark.parametrize("c", [0, 1])
def test_loop_has_no_seam(lib, clips, c):
    clip = clips[c]
    eps = 1e-4
    t = torch.tensor([clip.duration - eps, clip.duration + eps, 0.0, clip.duration], dtype=torch.float32)
    st = lib.state_at(torch.full((4,), c), t)
    f = lib.features(st)
    # across the seam the state moves by about velocity x 2 eps, like anywhere else in the clip
    jump = (f[1] - f[0]).abs().max().item()
    rate = np.abs(np.diff(np.concatenate([clip.joint_pos, clip.joint_vel], 1), axis=0)).max() / clip.dt
    assert jump <= rate * 2 * eps * 1.5 + 1e-5
    torch.testing.assert_close(f[3], f[2], atol=1e-5, rtol=0)  # t = duration is t = 0 again
    assert (
        abs((st.root_pos[3, 0] - st.root_pos[2, 0]).item() - (clip.root_pos[-1, 0] - clip.root_pos[0, 0]))
        < 1e-5
    )


def test_non_looping_clip_clamps_and_keeps_pairs_inside(clips):
    src = clips[0]
    n = 20
    arrays = {name: getattr(src, name)[:n] for name in MotionClip.ARRAYS}
    clip = MotionClip(name="part", fps=src.fps, loop=False, **arrays)
    lib = MotionLibrary([clip], [1.0], "cpu", DT)
    st = lib.state_at(torch.zeros(2, dtype=torch.long), torch.tensor([-1.0, 10.0]))
    torch.testing.assert_close(st.joint_pos[0], torch.as_tensor(src.joint_pos[0], dtype=torch.float32))
    torch.testing.assert_close(st.joint_pos[1], torch.as_tensor(src.joint_pos[n - 1], dtype=torch.float32))
    t = lib.sample_times(torch.zeros(5000, dtype=torch.long), margin=DT)
    assert t.min() >= 0 and t.max() <= clip.duration - DT
    with pytest.raises(ValueError, match="shorter than transition_dt"):
        MotionLibrary([clip], [1.0], "cpu", 1.0)


def test_reset_state_shapes_and_weights():
    lib = MotionLibrary.from_names(["walk", "trot"], [3.0, 1.0], "cpu", DT)
    st = lib.sample_reset_states(40000)
    shapes = {
        "root_pos": 3,
        "root_quat": 4,
        "base_lin_vel": 3,
        "base_ang_vel": 3,
        "joint_pos": 12,
        "joint_vel": 12,
        "foot_pos": 12,
    }
    for name, d in shapes.items():
        x = getattr(st, name)
        assert x.shape == (40000, d) and x.dtype == torch.float32 and x.device.type == "cpu", name
    assert st.clip.shape == (40000,) and st.clip.dtype == torch.long
    assert 0 <= st.phase.min() and st.phase.max() < 1
    assert abs((st.clip == 0).float().mean().item() - 0.75) < 0.01
    # phases are uniform within each clip
    assert abs(st.phase[st.clip == 1].mean().item() - 0.5) < 0.02
    g = [torch.Generator().manual_seed(5) for _ in range(2)]
    torch.testing.assert_close(
        lib.sample_reset_states(8, g[0]).joint_pos, lib.sample_reset_states(8, g[1]).joint_pos
    )


def test_clip_choice_is_the_inverse_cdf_of_numpy_searchsorted(clips):
    """Clip indices by weight against numpy's searchsorted (right side), at the CDF's steps and a
    zero-weight clip's, which is never chosen."""
    lib = MotionLibrary([clips[0], clips[1], clips[0]], [1.0, 0.0, 3.0], "cpu", DT)
    cdf = np.cumsum(np.array([1.0, 0.0, 3.0], dtype=np.float32) / np.float32(4.0))
    steps = np.array([0.0, 0.25, np.nextafter(np.float32(0.25), np.float32(0)), 0.9999999], dtype=np.float32)
    u = np.concatenate((steps, np.random.default_rng(3).random(500, dtype=np.float32)))
    got = lib._clips_at(torch.from_numpy(u)).numpy()
    want = np.minimum(np.searchsorted(lib._cdf.numpy(), u, side="right"), 2)
    np.testing.assert_array_equal(got, want)
    np.testing.assert_allclose(lib._cdf.numpy(), cdf)
    assert 1 not in got and got[:4].tolist() == [0, 2, 0, 2]


def test_amp_transitions_are_dt_apart(lib):
    g1 = torch.Generator().manual_seed(7)
    s, s_next = lib.sample_amp_transitions(2000, g1)
    assert s.shape == s_next.shape == (2000, AMP_LAYOUT.dim) and s.dtype == torch.float32
    g2 = torch.Generator().manual_seed(7)
    clip = lib.sample_clips(2000, g2)
    t = lib.sample_times(clip, DT, g2)
    torch.testing.assert_close(s, lib.features(lib.state_at(clip, t)))
    torch.testing.assert_close(s_next, lib.features(lib.state_at(clip, t + DT)))
    # the joint angles move by about the mean joint velocity x dt
    a, b = AMP_LAYOUT.split(s), AMP_LAYOUT.split(s_next)
    est = 0.5 * (a["joint_vel"] + b["joint_vel"]) * DT
    err = (b["joint_pos"] - a["joint_pos"] - est).abs()
    assert err.mean() < 0.01 and err.max() < 0.1


def test_features_layout_and_summaries(lib, clips):
    st = lib.sample_reset_states(16)
    f = AMP_LAYOUT.split(lib.features(st))
    torch.testing.assert_close(f["base_height"][:, 0], st.root_pos[:, 2])
    torch.testing.assert_close(f["foot_pos"], st.foot_pos)
    torch.testing.assert_close(f["joint_vel"], st.joint_vel)
    assert lib.clip_speeds == [c.mean_forward_speed for c in clips]
    assert np.isclose(lib.mean_base_height, np.mean([c.root_pos[:-1, 2].mean() for c in clips]), atol=1e-9)
    assert lib.clip_names == ["walk", "trot"]
    assert 0.3 < lib.mean_base_height < 0.36 and 0.4 < lib.clip_speeds[0] < lib.clip_speeds[1] < 1.2


def test_expert_buffer(lib):
    buf = ExpertBuffer(lib, 5000, seed=1, chunk=1500)
    again = ExpertBuffer(lib, 5000, seed=1, chunk=1500)
    torch.testing.assert_close(buf.s, again.s)
    s, s_next = buf(256)
    assert s.shape == (256, AMP_LAYOUT.dim) and s_next.shape == s.shape and s.device == lib.device
    rows = (s[:, None, :] == buf.s[None]).all(-1)
    assert rows.any(1).all()  # every sample is a stored pair
    idx = rows.float().argmax(1)
    torch.testing.assert_close(s_next, buf.s_next[idx])
    with pytest.raises(ValueError, match="size must be >= 1"):
        ExpertBuffer(lib, 0)


def test_bad_library_input():
    with pytest.raises(ValueError, match=r"no motion clip 'gallop' \(shipped clips: \['trot', 'walk'\]"):
        MotionLibrary.from_names(["gallop"], [1.0], "cpu", DT)
    with pytest.raises(ValueError, match="2 clips but 1 weights"):
        MotionLibrary.from_names(["walk", "trot"], [1.0], "cpu", DT)
    with pytest.raises(ValueError, match="weights must be >= 0"):
        MotionLibrary.from_names(["walk"], [-1.0], "cpu", DT)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_sampling_on_cuda():
    lib = MotionLibrary.from_names(["walk", "trot"], [1.0, 1.0], "cuda", DT)
    st = lib.sample_reset_states(64)
    assert st.joint_pos.device.type == "cuda" and st.clip.device.type == "cuda"
    s, _ = ExpertBuffer(lib, 1000, seed=0)(32)
    assert s.device.type == "cuda"


def test_reset_states_from_uniforms_are_the_sampled_reset_states(lib):
    """reset_states_at (the env's reset, from its own draws) at the uniforms sample_reset_states draws,
    clips then phases, gives its states bit for bit."""
    g = [torch.Generator().manual_seed(11) for _ in range(2)]
    sampled = lib.sample_reset_states(64, g[0])
    split = lib.reset_states_at(torch.rand(64, generator=g[1]), torch.rand(64, generator=g[1]))
    for name in (
        "root_pos",
        "root_quat",
        "joint_pos",
        "joint_vel",
        "base_lin_vel",
        "foot_pos",
        "clip",
        "phase",
    ):
        assert torch.equal(getattr(split, name), getattr(sampled, name)), name
    assert torch.equal(g[0].get_state(), g[1].get_state())  # the same numbers drawn, no more
