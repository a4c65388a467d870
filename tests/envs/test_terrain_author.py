"""terrain=author (envs/terrain_author.py): tile heights, layout and the author's curriculum rule by hand."""

import numpy as np
import pytest
import torch

from ampbench.envs import terrain_author as TA
from ampbench.envs.config import BackendConfig, EnvConfig, RandomizationConfig, TerrainConfig
from ampbench.envs.go2_env import Go2Env

AUTHOR = TerrainConfig(name="author", curriculum=True, levels=10, columns=3, tile_size=12.0, resolution=0.1)


def test_wave_tile_by_hand():
    h = TA.tile_heights("wave", 120, 0.1, np.random.default_rng(0))
    # h = trunc(30 cos(j / div) + 30 sin(i / div)) x 5 mm, div = 120 / (2 pi): i along x, j along y
    assert h[30, 0] == pytest.approx(0.30)  # sin(pi / 2) + cos(0)
    assert h[0, 60] == pytest.approx(-0.15)  # sin(0) + cos(pi)
    assert h[90, 60] == pytest.approx(-0.30)
    assert h.max() <= 0.30 + 1e-9 and h.min() >= -0.30 - 1e-9


def test_bump_tile_steps_range_and_coarse_grid():
    h = TA.tile_heights("bumps", 120, 0.1, np.random.default_rng(0))
    units = h / 0.005
    assert np.allclose(units, np.round(units)) and h.min() >= -0.03 - 1e-9 and h.max() <= 0.03 + 1e-9
    assert len(np.unique(h)) > 5


def test_curriculum_rule_by_hand():
    z = torch.zeros(6, dtype=torch.long)
    levels = torch.tensor([3, 3, 3, 9, 0, 3])
    success = torch.tensor([1, 0, 0, 1, 0, 0])
    fail = torch.tensor([0, 2, 0, 0, 2, 1])
    score = torch.tensor([0.7, 0.5, 0.7, 0.7, 0.5, 0.7])
    dist = torch.tensor([8.0, 8.0, 5.0, 8.0, 8.0, 8.0])
    lv, col, s, f = TA.update_rows(levels, z, success, fail, score, dist, 12.0, 10, 3)
    # 0: second success in a row -> up; 1: third long slow episode -> down; 2: too short -> both streaks reset
    # 3: passing on the top row -> next column, top row kept; 4: row 0 never moves down; 5: first success
    assert lv.tolist() == [4, 2, 3, 9, 0, 3]
    assert col.tolist() == [0, 0, 0, 1, 0, 0]
    assert s.tolist() == [2, 0, 0, 2, 0, 1] and f.tolist() == [0, 3, 0, 0, 3, 0]


def test_layout_and_height_lookup():
    t = TA.AuthorTerrain(AUTHOR, torch.device("cpu"))
    assert t.grid.shape == (1201, 361) and t.offset == pytest.approx(0.30)
    torch.testing.assert_close(
        t.origin(torch.tensor([0, 9]), torch.tensor([0, 2])), torch.tensor([[6.0, 6.0], [114.0, 30.0]])
    )
    xy = torch.tensor(
        [[24.0 + 3.0, 24.0], [3.05, 1.0], [-1.0, 5.0]]
    )  # wave tile (2, 2) at x 3 m in it; between vertices; off the grid
    h = t.height_at(xy)
    assert h[0].item() == pytest.approx(0.30 + 0.30)  # raised by the offset
    assert h[1].item() == pytest.approx(0.5 * (t.grid[30, 10] + t.grid[31, 10]).item(), abs=1e-6)
    assert h[2].item() == 0.0


def test_env_places_worlds_on_column_zero_rows_zero_to_two():
    env = Go2Env(
        EnvConfig(randomization=RandomizationConfig(enabled=False)),
        AUTHOR,
        BackendConfig(name="mujoco", threads=1),
        8,
        seed=0,
    )
    td = env.reset()
    assert (env.columns == 0).all() and (env.levels <= 2).all()
    st = env.inspect()
    assert (st["base_pos"][:, 2] > env.terrain.height_at(st["base_pos"][:, :2]) + 0.1).all()
    td["action"] = torch.zeros(8, 12)
    full, _ = env.step_and_maybe_reset(td)
    assert torch.isfinite(full["next", "observation"]).all()


def test_env_moves_a_world_up_after_two_successes():
    env = Go2Env(
        EnvConfig(randomization=RandomizationConfig(enabled=False)),
        AUTHOR,
        BackendConfig(name="mujoco", threads=1),
        2,
        seed=0,
    )
    env.reset()
    start = env.levels.clone()
    from tensordict import TensorDict

    for _ in range(2):
        far = env.terrain.origin(env.levels, env.columns) + torch.tensor([8.0, 0.0])  # 8 m > 7.2 m
        env.physics.qpos[:, :2] = far.double()
        env.tracking_sum.fill_(0.9 * env.cfg.max_episode_steps)  # mean kernel 0.9 > 0.6
        env.reset(TensorDict({"_reset": torch.tensor([[True], [False]])}, batch_size=[2]))
    assert env.levels.tolist() == [int(start[0]) + 1, int(start[1])]
