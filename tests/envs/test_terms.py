"""Each task reward term against a value worked out by hand on a constructed two-world state."""

import math

import pytest
import torch

from ampbench.envs import terms as T


@pytest.fixture
def state():
    jp = torch.zeros(2, 12)
    jp[0, 0] = 1.2  # beyond an upper soft limit of 1.0 by 0.2
    jp[1, 3] = -1.5  # beyond a lower soft limit of -1.0 by 0.5
    acc = torch.zeros(2, 12)
    acc[0, :2] = torch.tensor([3.0, 4.0])
    tq = torch.zeros(2, 12)
    tq[1, 5] = 2.0
    tq[1, 6] = -1.0
    return T.TaskState(
        command=torch.tensor([1.0, 0.5]),
        base_lin_vel=torch.tensor([[0.5, 0.1, 0.2], [0.5, 0.0, -0.3]]),
        base_ang_vel=torch.tensor([[0.1, 0.2, 0.3], [0.0, -1.0, 2.0]]),
        base_height=torch.tensor([0.30, 0.20]),
        joint_pos=jp,
        joint_acc=acc,
        torques=tq,
        foot_force=torch.tensor([[50.0, 150.0, 100.0, 0.0], [230.0, 0.0, 0.0, 0.0]]),
        collision_force=torch.tensor([[0.0] * 8, [5.0, 0.5, 2.0, 0, 0, 0, 0, 0]]),
    )


@pytest.fixture
def params():
    return T.TermParams(
        tracking_sigma=0.25,
        base_height_target=0.32,
        contact_force_limit=100.0,
        soft_lower=torch.full((12,), -1.0),
        soft_upper=torch.full((12,), 1.0),
    )


CASES = {
    "tracking_lin_vel_x": [math.exp(-0.25 / 0.25), 1.0],
    "lin_vel_z": [0.04, 0.09],
    "ang_vel_xy": [0.01 + 0.04, 1.0],
    "ang_vel_z": [0.09, 4.0],
    "base_height": [0.0004, 0.0144],
    "collision": [0.0, 2.0],  # 5 N and 2 N count, 0.5 N is below the 1 N threshold
    "feet_contact_forces": [50.0, 130.0],
    "dof_acc": [25.0, 0.0],
    "dof_pos_limits": [0.2, 0.5],
    "torques": [0.0, 5.0],
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_term_matches_hand_value(name, state, params):
    got = T.TERMS[name](state, params)
    assert got.shape == (2,)
    torch.testing.assert_close(got, torch.tensor(CASES[name]), rtol=1e-5, atol=1e-6)


def test_compute_terms_scales_by_scale_and_dt(state, params):
    scales = {k: 0.0 for k in T.TERMS}
    scales.update(tracking_lin_vel_x=240.0, torques=-5e-5)
    out = T.compute_terms(state, params, scales, dt=0.03)
    assert set(out) == {"tracking_lin_vel_x", "torques"}
    torch.testing.assert_close(
        out["tracking_lin_vel_x"], torch.tensor([240 * 0.03 * math.exp(-1), 240 * 0.03])
    )
    torch.testing.assert_close(out["torques"], torch.tensor([0.0, -5e-5 * 0.03 * 5.0]))


def test_soft_limits_shrink_about_the_middle():
    lo, hi = T.soft_limits(torch.tensor([-1.0, 0.0]), torch.tensor([1.0, 4.0]), 0.9)
    torch.testing.assert_close(lo, torch.tensor([-0.9, 0.2]))
    torch.testing.assert_close(hi, torch.tensor([0.9, 3.8]))
