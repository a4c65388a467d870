"""terrain=author: the terrain and curriculum of the paper author's public code (AMP_for_hardware 1e86d305).

Layout (TCFG = legged_gym/envs/go2/go2_config_amp_sac_terrain.py, ET = legged_gym/utils/earth_terrain.py,
ENV = legged_gym/envs/base/legged_robot_optimized.py): ``levels`` rows along x (the walking
direction) by ``columns`` columns along y of ``tile_size`` square tiles sampled every
``resolution`` m (TCFG 10 x 3, 12 m, 0.1 m). Every row is alike: ET computes a difficulty it never
uses. Columns 0 and 1 hold Isaac Gym's ``random_uniform_terrain`` (heights drawn from -3..3 cm
in 5 mm steps on a 0.2 m grid, interpolated, truncated to 5 mm units), column 2 its
``wave_terrain`` with one wave, h = 0.15 (sin(2 pi x / 12) + cos(2 pi y / 12)) m in tile
coordinates (TCFG ``uneven_terrain_amplitude`` 0.3, halved by Isaac Gym). The grid's corner is
the world origin; MuJoCo's heightfield cannot go below 0, so the whole field is raised by its
lowest point (``offset``) and the plane around it lies that much lower (robots that walk off the
grid fall, as they would off the author's Isaac Gym heightfield).

Curriculum (ENV ``_update_terrain_curriculum``): at each reset but the first, an episode succeeds
when its tracking kernel's mean over a full-length episode is above 0.6 and the base ended more
than 0.6 tile lengths (7.2 m) from its tile's centre; two successes in a row move the world up a
row, three long (> 7.2 m) but unsuccessful ones in a row move it down; passing on the top row moves
it to the next column (clamped at the last), staying on the top row. Worlds start in column 0 on
rows 0-2 (TCFG ``max_init_terrain_level`` 2).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from ampbench.envs.config import TerrainConfig

BUMP_RANGE = (-0.03, 0.03)  # m: ET random_uniform_terrain(min_height, max_height), TCFG obstacle_height
BUMP_STEP = 0.005  # m: height step, also TCFG vertical_scale (heights truncated to it)
BUMP_GRID = 0.2  # m: downsampled_scale
WAVE_AMPLITUDE = 0.15  # m: 0.5 x TCFG uneven_terrain_amplitude 0.3
COLUMN_KIND = ("bumps", "bumps", "wave")  # ET: terrain_proportions [0, 0.5, 0.5] by column
MAX_INIT_ROW = 2
DISTANCE_SHARE = 0.6  # of the tile length
SUCCESS_STREAK, FAIL_STREAK = 2, 3
SEED = 0  # the bumps' draws (the author's come from numpy's global generator)


def tile_heights(kind: str, n: int, resolution: float, rng: np.random.Generator) -> np.ndarray:
    """[n, n] heights (m) of one tile, first index along x, as Isaac Gym's terrain_utils make them."""
    if kind == "wave":
        div = n / (2 * math.pi)
        i = np.arange(n)[:, None]
        j = np.arange(n)[None, :]
        units = WAVE_AMPLITUDE / BUMP_STEP
        return np.trunc(units * np.cos(j / div) + units * np.sin(i / div)) * BUMP_STEP
    size = n * resolution
    k = int(size / BUMP_GRID)
    values = np.arange(BUMP_RANGE[0], BUMP_RANGE[1] + BUMP_STEP / 2, BUMP_STEP)
    coarse = rng.choice(values, (k, k))
    grid_c, grid_f = np.linspace(0, size, k), np.linspace(0, size, n)
    rows = np.stack([np.interp(grid_f, grid_c, coarse[r]) for r in range(k)])  # [k, n] along y
    fine = np.stack([np.interp(grid_f, grid_c, rows[:, c]) for c in range(n)], axis=1)  # [n, n]
    return np.trunc(fine / BUMP_STEP) * BUMP_STEP


def update_rows(
    levels, columns, success_streak, fail_streak, score, distance, tile: float, rows: int, cols: int
):
    """The author's curriculum rule for the worlds given: (levels, columns, success, fail streaks)."""
    long_enough = distance > DISTANCE_SHARE * tile
    passed = (score > 0.6) & long_enough
    success = torch.where(passed, success_streak + 1, torch.zeros_like(success_streak))
    fail = torch.where(~passed & long_enough, fail_streak + 1, torch.zeros_like(fail_streak))
    up = success >= SUCCESS_STREAK
    down = (fail >= FAIL_STREAK) & (levels > 0)
    new_levels = (levels + up.long() - down.long()).clamp(0, rows - 1)
    top = (new_levels == rows - 1) & up
    new_columns = torch.where(top, (columns + 1).clamp(max=cols - 1), columns)
    return new_levels, new_columns, success, fail


class AuthorTerrain:
    """The author's tile grid as a heightfield, its analytic height lookup and its curriculum."""

    def __init__(self, cfg: TerrainConfig, device: torch.device):
        if cfg.in_observation:
            raise ValueError(
                "terrain=author has no terrain parameters to observe: set terrain.in_observation=false"
            )
        self.cfg, self.device = cfg, device
        self.levels, self.columns = cfg.levels, cfg.columns
        self.tile, self.res = float(cfg.tile_size), float(cfg.resolution)
        n = int(round(self.tile / self.res))
        rng = np.random.default_rng(SEED)
        h = np.zeros((self.levels * n, self.columns * n))
        for i in range(self.levels):
            for j in range(self.columns):
                h[i * n : (i + 1) * n, j * n : (j + 1) * n] = tile_heights(
                    COLUMN_KIND[j % 3], n, self.res, rng
                )
        h = np.concatenate((h, h[-1:]), 0)  # one more vertex row/column: spacing exactly res
        h = np.concatenate((h, h[:, -1:]), 1)
        self.offset = float(-h.min())
        self.grid = torch.as_tensor(h + self.offset, dtype=torch.float32, device=device)  # [x, y] vertices
        self.size = ((h.shape[0] - 1) * self.res, (h.shape[1] - 1) * self.res)
        self._streaks = None

    def heightfield(self) -> tuple[np.ndarray, tuple[float, float, float], tuple[float, float]]:
        """Heights [nrow (y), ncol (x)] (>= 0), MuJoCo's (half x, half y, base depth) and the centre."""
        g = self.grid.cpu().double().numpy().T
        return g, (self.size[0] / 2, self.size[1] / 2, 0.1), (self.size[0] / 2, self.size[1] / 2)

    def check_reach(self, max_speed: float, seconds: float) -> None:
        """No check: as in the author's setup, a long fast walk may leave the grid."""

    def origin(self, level: torch.Tensor, column: torch.Tensor) -> torch.Tensor:
        """World xy [N, 2] of the centre of tile (row level, column)."""
        return torch.stack(((level.float() + 0.5) * self.tile, (column.float() + 0.5) * self.tile), -1)

    def height_at(self, xy: torch.Tensor) -> torch.Tensor:
        """Surface height [N] under each xy: bilinear between the grid's vertices; the plane (0) off it."""
        u, v = xy[:, 0] / self.res, xy[:, 1] / self.res
        nx, ny = self.grid.shape
        inside = (u >= 0) & (u <= nx - 1) & (v >= 0) & (v <= ny - 1)
        i0 = u.floor().long().clamp(0, nx - 2)
        j0 = v.floor().long().clamp(0, ny - 2)
        fu, fv = (u - i0).clamp(0, 1), (v - j0).clamp(0, 1)
        g = self.grid
        h = (
            g[i0, j0] * (1 - fu) * (1 - fv)
            + g[i0 + 1, j0] * fu * (1 - fv)
            + g[i0, j0 + 1] * (1 - fu) * fv
            + g[i0 + 1, j0 + 1] * fu * fv
        )
        return h * inside

    def params_at(self, xy: torch.Tensor) -> torch.Tensor:
        """(amplitude, wavelength) [N, 2] of the tile under each xy: bumps (0.03, 0.2), wave (0.15, 12)."""
        col = (xy[:, 1] / self.tile).floor().long().clamp(0, self.columns - 1)
        wave = (col % 3 == 2).float()
        return torch.stack((0.03 + 0.12 * wave, BUMP_GRID + (self.tile - BUMP_GRID) * wave), -1)

    def update_curriculum(self, env, where) -> None:
        """Go2Env's curriculum hook: place worlds at the first reset, then apply :func:`update_rows`."""
        n = env.n
        if self._streaks is None:
            self._streaks = torch.zeros(2, n, dtype=torch.long, device=env.device)
        if env._first_reset:
            env.levels.copy_(
                torch.randint(0, MAX_INIT_ROW + 1, (n,), generator=env.rng, device=env.device).clamp(
                    max=self.levels - 1
                )
            )
            env.columns.zero_()
            return
        if not self.cfg.curriculum:
            return
        xy = env.physics.qpos[:, :2].to(env.device, torch.float32)
        distance = (xy - self.origin(env.levels, env.columns)).norm(dim=-1)
        score = env.tracking_sum / env.cfg.max_episode_steps
        lv, col, s, f = update_rows(
            env.levels,
            env.columns,
            self._streaks[0],
            self._streaks[1],
            score,
            distance,
            self.tile,
            self.levels,
            self.columns,
        )
        env.levels.copy_(where(lv, env.levels))
        env.columns.copy_(where(col, env.columns))
        self._streaks[0].copy_(where(s, self._streaks[0]))
        self._streaks[1].copy_(where(f, self._streaks[1]))
