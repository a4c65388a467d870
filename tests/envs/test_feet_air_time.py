"""legged_gym's feet-air-time term: per-foot air time rewarded at landing, by hand and inside Go2Env."""

import pytest
import torch
from tensordict import TensorDict

from ampbench.envs import terms as T
from ampbench.envs.config import BackendConfig, EnvConfig, RewardScales, TerrainConfig
from ampbench.envs.go2_env import Go2Env

DT = 0.03
PARAMS = T.TermParams(
    tracking_sigma=0.25,
    base_height_target=0.32,
    contact_force_limit=100.0,
    soft_lower=torch.full((12,), -1.0),
    soft_upper=torch.full((12,), 1.0),
)


def walk(forces: list[list[float]], command: float, scale: float = 1.0) -> list[float]:
    """World 0's scaled feet_air_time term for a sequence of foot forces (one row of 4 per step)."""
    air, last = torch.zeros(1, 4), torch.zeros(1, 4, dtype=torch.bool)
    zeros = torch.zeros(1, 12)
    scales = {k: 0.0 for k in T.TERMS} | {"feet_air_time": scale}
    out = []
    for f in forces:
        force = torch.tensor([f])
        now, first, air, last = T.update_air_time(air, last, force, DT)
        s = T.TaskState(
            torch.tensor([command]),
            torch.zeros(1, 3),
            torch.zeros(1, 3),
            torch.zeros(1),
            zeros,
            zeros,
            zeros,
            force,
            torch.zeros(1, 8),
            foot_air_time=now,
            foot_first_contact=first,
        )
        out.append(float(T.compute_terms(s, PARAMS, scales, DT)["feet_air_time"][0]))
    return out


@pytest.mark.parametrize("k", [5, 20, 30])
def test_foot_in_the_air_k_steps_then_landing(k):
    down, up = [50.0] * 4, [50.0, 0.0, 50.0, 50.0]  # foot 1 lifts, the others stay down
    got = walk([down] + [up] * k + [down, down], command=1.0, scale=2.0)
    expected = (k * DT - 0.5) * 2.0 * DT  # at the landing step only
    assert got[: k + 1] == [0.0] * (k + 1)
    assert got[k + 1] == pytest.approx(expected, rel=1e-5)
    assert got[k + 2] == 0.0  # standing: no second reward


def test_two_feet_landing_add_and_a_short_flicker_counts_as_contact():
    down = [50.0] * 4
    both_up = [0.0, 0.0, 50.0, 50.0]
    got = walk([down] + [both_up] * 10 + [down], command=0.8)
    assert got[-1] == pytest.approx(2 * (10 * DT - 0.5) * DT, rel=1e-5)
    # one step off the ground is still a contact (OR with the last step's): no landing reward
    assert walk([down, both_up, down, down], command=0.8) == [0.0] * 4
    # a foot force of 1 N or less is no contact
    assert walk([down] + [[1.0, 1.0, 50, 50]] * 10 + [down], command=0.8)[-1] != 0.0


def test_no_reward_at_a_small_command():
    down, up = [50.0] * 4, [0.0, 50.0, 50.0, 50.0]
    assert walk([down] + [up] * 20 + [down], command=0.1)[-1] == 0.0
    assert walk([down] + [up] * 20 + [down], command=-0.5)[-1] == pytest.approx(
        (20 * DT - 0.5) * DT, rel=1e-5
    )


def test_default_scale_is_zero_and_the_env_leaves_the_term_out():
    assert RewardScales().feet_air_time == 0.0
    env = Go2Env(EnvConfig(), TerrainConfig(), BackendConfig(name="mujoco", threads=1), 2, seed=0)
    assert "feet_air_time" not in env.observation_spec["reward_terms"].keys()


def test_env_tracks_air_time_and_reset_worlds_start_from_zero():
    cfg = EnvConfig(rewards=RewardScales(feet_air_time=1.0))
    env = Go2Env(cfg, TerrainConfig(), BackendConfig(name="mujoco", threads=1), 2, seed=0)
    td = env.reset()
    assert "feet_air_time" in env.observation_spec["reward_terms"].keys()
    for _ in range(3):
        td["action"] = torch.zeros(2, 12)
        td = env.step(td)["next"]
    assert (env.feet_air >= 0).all() and env.feet_air.shape == (2, 4)
    env.feet_air.fill_(0.4)
    env.last_foot_contact.fill_(True)
    env._reset(
        TensorDict({"_reset": torch.tensor([[True], [False]])}, batch_size=[2])
    )  # masked reset of world 0
    torch.testing.assert_close(env.feet_air, torch.tensor([[0.0] * 4, [0.4] * 4]))
    assert env.last_foot_contact.tolist() == [[False] * 4, [True] * 4]


def test_graph_path_resets_air_time_of_done_worlds():
    """The CUDA-graph code path (eager, on the CPU) with the term on: the same rewards as the plain path."""
    cfg = EnvConfig(rewards=RewardScales(feet_air_time=1.0), max_episode_steps=3)
    ref, env = (
        Go2Env(cfg, TerrainConfig(), BackendConfig(name="mujoco", threads=1), 3, seed=0) for _ in range(2)
    )
    env._make_graphs(eager=True)
    tds = [e.reset() for e in (ref, env)]
    for _ in range(7):
        outs = []
        for k, e in enumerate((ref, env)):
            tds[k]["action"] = torch.full((3, 12), 0.3)
            full, tds[k] = e.step_and_maybe_reset(tds[k])
            outs.append(full)
        torch.testing.assert_close(
            outs[0]["next", "reward_terms", "feet_air_time"], outs[1]["next", "reward_terms", "feet_air_time"]
        )
        done = outs[1]["next", "done"].squeeze(-1)
        assert (env.feet_air[done] == 0).all() and not env.last_foot_contact[done].any()
    torch.testing.assert_close(ref.feet_air, env.feet_air)
