"""Gait extraction on a synthetic rollout with known stance, cycles and ranges of motion."""

import numpy as np
import pytest

from tests.analysis._analysis_fixtures import synthetic_rollout
from ampbench.analysis.config import AnalysisConfig
from ampbench.analysis.gait import (
    LEFT_JOINTS,
    command_segments,
    dtw,
    gait_cycles,
    range_of_motion,
    stance_from_force,
    stance_from_height,
    summarise,
    touchdowns,
)
from ampbench.analysis.sources import rollout_segments


def test_stance_thresholds():
    np.testing.assert_array_equal(
        stance_from_force(np.array([[0.5, 1.0, 1.5, 30.0]])), [[False, False, True, True]]
    )
    np.testing.assert_array_equal(
        stance_from_height(np.array([0.0, 0.019, 0.02, 0.05])), [True, True, False, False]
    )
    np.testing.assert_array_equal(stance_from_force(np.array([[5.0]]), threshold=10.0), [[False]])


def test_cycles_cut_at_front_left_touchdowns():
    ev = synthetic_rollout(period=20, cycles=6)
    stance = stance_from_force(ev["foot_contact_force"])
    # FL is in stance at phase < 0.5; it touches down again at every period start (frame 0 is no touchdown).
    np.testing.assert_array_equal(touchdowns(stance[:, 0]), [20, 40, 60, 80, 100])
    assert gait_cycles(stance, 0.03) == [(20, 40), (40, 60), (60, 80), (80, 100)]
    assert gait_cycles(stance, 0.03, start=30, stop=90) == [(40, 60), (60, 80)]
    assert gait_cycles(stance, 0.03, min_time=0.7) == []  # 20 frames * 0.03 s = 0.6 s


def test_rom_contact_pattern_and_duty_factor():
    ev = synthetic_rollout(period=20, cycles=6)
    cfg = AnalysisConfig(settle_time=0.0)
    (seg,) = rollout_segments(ev, cfg, speeds={})
    assert seg.cycles == [(20, 40), (40, 60), (60, 80), (80, 100)] and seg.label == "command 0.80 m/s"
    rom = range_of_motion(seg.joint_pos, seg.cycles)
    # Joint j = 0.3 + 0.05 (j+1) sin(2 pi k / 20): max - min over k = 0..19 is 2 * 0.05 (j+1) (k = 5, 15).
    expected = np.array([2 * 0.05 * (j + 1) for j in LEFT_JOINTS])
    np.testing.assert_allclose(rom, np.tile(expected, (4, 1)))
    st = summarise("trot", [seg])
    np.testing.assert_allclose(st.rom_mean, expected)
    np.testing.assert_allclose(st.rom_std, 0.0, atol=1e-12)
    assert st.n_cycles == 4 and st.cycle_time[0] == pytest.approx(0.6)
    # FL and RR in stance for the first half of the cycle, FR and RL in the second half.
    np.testing.assert_allclose(st.duty, [0.5, 0.5, 0.5, 0.5])
    np.testing.assert_array_equal(st.contact[:50, 0], 1.0)
    np.testing.assert_array_equal(st.contact[50:100, 0], 0.0)
    np.testing.assert_array_equal(st.contact[:, 3], st.contact[:, 0])
    np.testing.assert_array_equal(st.contact[:100, 1], 1.0 - st.contact[:100, 0])
    # FL hip over the normalised cycle: the sine at phase 0, 25 % and 50 %.
    np.testing.assert_allclose(st.fl_mean[[0, 25, 50], 0], [0.3, 0.35, 0.3], atol=1e-3)


def test_command_schedule_segments():
    cmd = np.r_[np.full(100, 0.5), np.full(100, 1.5)]
    ev = synthetic_rollout(period=20, cycles=10, command=cmd)
    assert command_segments(cmd, 0.03, settle=0.3) == [(10, 100, 0.5), (110, 200, 1.5)]
    segs = rollout_segments(ev, AnalysisConfig(settle_time=0.3), speeds={"walk": 0.6, "trot": 1.3})
    assert [s.label for s in segs] == ["walk", "trot"]
    assert segs[0].cycles == [(20, 40), (40, 60), (60, 80)]
    assert segs[1].cycles == [(120, 140), (140, 160), (160, 180)]


def test_dtw_hand_computed():
    # Identical up to a repeated frame: the warp absorbs the repetition, distance 0.
    total, length = dtw(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 1.0, 2.0]))
    assert total == 0.0 and length == 4
    # x = [0, 2], y = [1]: both frames match y's only frame, cost |0-1| + |2-1| = 2 over 2 steps.
    assert dtw(np.array([0.0, 2.0]), np.array([1.0])) == (2.0, 2)
    # 2-D Euclidean frame cost: [(0,0)] vs [(3,4)] = 5.
    assert dtw(np.array([[0.0, 0.0]]), np.array([[3.0, 4.0]])) == (5.0, 1)


def test_dtw_to_reference_per_cycle():
    from ampbench.analysis.gait import GaitSegment, dtw_to_reference

    ev = synthetic_rollout(period=20, cycles=6)
    (seg,) = rollout_segments(ev, AnalysisConfig(settle_time=0.0), speeds={})
    # The reference is the same gait: every rollout cycle warps onto it at zero cost.
    same = GaitSegment("ref", seg.dt, seg.joint_pos, seg.stance, [(20, 40)])
    np.testing.assert_allclose(dtw_to_reference(seg, same), 0.0, atol=1e-12)
    # A still pose against the same pose 0.1 rad higher on all 12 joints: whatever the warp,
    # every matched frame pair costs sqrt(12 * 0.1^2).
    still = GaitSegment("still", seg.dt, np.full_like(seg.joint_pos, 0.3), seg.stance, seg.cycles)
    shifted = GaitSegment("ref", seg.dt, np.full_like(seg.joint_pos, 0.4), seg.stance, [(20, 40)])
    costs = dtw_to_reference(still, shifted)
    assert len(costs) == 4
    np.testing.assert_allclose(costs, np.sqrt(12 * 0.1**2), rtol=1e-9)
    # A sine against its copy 0.1 rad higher: warping can only lower the cost below that.
    up = GaitSegment("ref", seg.dt, seg.joint_pos + 0.1, seg.stance, [(20, 40)])
    assert all(0.0 < c <= np.sqrt(12 * 0.1**2) + 1e-12 for c in dtw_to_reference(seg, up))


def test_terrain_note_names_the_wave_level_of_the_rollouts():
    from ampbench.analysis.report_gait import terrain_note

    wave = {
        "terrain_name": np.asarray("wave"),
        "terrain_cell": np.asarray([5, 0]),
        "terrain_amplitude": np.full(10, 0.015),
        "terrain_wavelength": np.full(10, 0.4),
    }
    flat = {"terrain_name": np.asarray("flat"), "terrain_cell": np.asarray([0, 0])}
    assert terrain_note([(None, wave)]) == ", on wave level 5 (surface 0-3.0 cm, wavelength 0.40 m)"
    assert terrain_note([(None, flat), (None, {})]) == ""  # flat ground, or an eval.npz from before
