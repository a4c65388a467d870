"""Dog-gait generator and the shipped clips: contact patterns, duty factors, frame counts."""

from __future__ import annotations

import numpy as np
import pytest

from ampbench.envs.go2 import robot
from ampbench.envs.motions.build import build_clip
from ampbench.envs.motions.gait import GaitConfig, generate, stance_mask, trot_config, walk_config
from ampbench.envs.motions.retarget import foot_world

FL, FR, RL, RR = range(4)


def touchdowns(contact: np.ndarray) -> list[list[int]]:
    """Frames (within one period) where each foot goes from swing to stance, cyclically."""
    prev = np.roll(contact, 1, axis=0)
    return [np.flatnonzero(contact[:, leg] & ~prev[:, leg]).tolist() for leg in range(4)]


@pytest.fixture(scope="module")
def clips():
    return {name: build_clip(name) for name in ("walk", "trot")}


@pytest.mark.parametrize("name,frames,duration", [("walk", 55, 1.134), ("trot", 40, 0.819)])
def test_frame_counts_and_durations(clips, name, frames, duration):
    clip = clips[name]
    assert clip.num_frames == frames and clip.loop
    assert np.isclose(clip.dt, 0.021) and np.isclose(clip.duration, duration)
    # one gait cycle: the last frame repeats the first pose one stride further on
    np.testing.assert_allclose(clip.joint_pos[-1], clip.joint_pos[0], atol=1e-9)
    np.testing.assert_allclose(clip.root_pos[-1, 1:], clip.root_pos[0, 1:], atol=1e-9)


def test_walk_is_four_beat_lateral_sequence(clips):
    clip = clips["walk"]
    period = clip.period_frames
    td = touchdowns(clip.foot_contact[:period])
    assert all(len(t) == 1 for t in td), td  # one footfall per foot per cycle
    phase = np.array([t[0] for t in td]) / period
    order = [RL, FL, RR, FR]  # LH, LF, RH, RF
    gaps = np.diff(phase[order + order[:1]]) % 1.0
    np.testing.assert_allclose(gaps, 0.25, atol=1.5 / period)


def test_trot_moves_diagonal_pairs(clips):
    clip = clips["trot"]
    period = clip.period_frames
    c = clip.foot_contact[:period]
    assert (c[:, FL] == c[:, RR]).mean() > 0.9 and (c[:, FR] == c[:, RL]).mean() > 0.9
    td = touchdowns(c)
    assert all(len(t) == 1 for t in td), td
    phase = np.array([t[0] for t in td]) / period
    assert abs(phase[FL] - phase[RR]) <= 1.5 / period and abs(phase[FR] - phase[RL]) <= 1.5 / period
    np.testing.assert_allclose((phase[FR] - phase[FL]) % 1.0, 0.5, atol=1.5 / period)


@pytest.mark.parametrize("name,low,high", [("walk", 0.6, 0.75), ("trot", 0.4, 0.55)])
def test_duty_factors_in_ranges(clips, name, low, high):
    clip = clips[name]
    cfg = {"walk": walk_config, "trot": trot_config}[name]()
    duty = clip.foot_contact[: clip.period_frames].mean(0)
    assert np.all(duty >= low) and np.all(duty <= high), duty
    np.testing.assert_allclose(duty, cfg.duty_factor, atol=2.0 / clip.period_frames)
    # contacts found from foot heights agree with the generator's own stance frames
    assert (clip.foot_contact != stance_mask(cfg)).mean() < 0.05


@pytest.mark.parametrize("name", ["walk", "trot"])
def test_planted_feet_rest_on_ground_without_slip(clips, name):
    clip = clips[name]
    cfg = {"walk": walk_config, "trot": trot_config}[name]()
    feet = foot_world(clip.root_pos, clip.root_quat, clip.foot_pos)
    stance = stance_mask(cfg)
    np.testing.assert_allclose(feet[..., 2][stance], robot.FOOT_RADIUS, atol=1e-6)
    assert feet[..., 2][~stance].min() > robot.FOOT_RADIUS
    assert not clip.ik_clamped.any()
    for leg in range(4):  # within one stance phase the foot stays put (< 1 mm)
        idx = np.flatnonzero(stance[: clip.period_frames, leg])
        runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
        for run in runs:
            assert np.ptp(feet[run, leg, 0]) < 1e-3 and np.ptp(feet[run, leg, 1]) < 1e-3


def test_clip_speed_is_advance_over_duration(clips):
    for name, cfg in (("walk", walk_config()), ("trot", trot_config())):
        clip = clips[name]
        advance = clip.root_pos[-1, 0] - clip.root_pos[0, 0]
        # base-frame x velocity: trunk pitch tilts a little of the vertical bob into it
        assert np.isclose(clip.mean_forward_speed, advance / clip.duration, rtol=5e-3)
    assert clips["trot"].mean_forward_speed > 1.5 * clips["walk"].mean_forward_speed


def test_generator_keypoints_geometry():
    cfg = walk_config()
    kp = generate(cfg).keypoints
    stance = stance_mask(cfg)
    assert np.allclose(kp[..., 2, 2][stance], 0.0) and (kp[..., 2, 2][~stance] > 0).all()
    np.testing.assert_allclose(kp[..., 2, 2].max(0), cfg.swing_height, rtol=0.02)
    limbs = np.array([cfg.front_limb] * 2 + [cfg.hind_limb] * 2)
    upper = np.linalg.norm(kp[:, :, 1] - kp[:, :, 0], axis=-1)
    np.testing.assert_allclose(upper, np.broadcast_to(limbs[:, 0], upper.shape), rtol=1e-2)


def test_bad_gait_parameters():
    with pytest.raises(ValueError, match="gait 'walk': duty_factor"):
        generate(GaitConfig(duty_factor=1.2))
    with pytest.raises(ValueError, match="frames must be >= 3"):
        generate(GaitConfig(frames=2))
