"""Terrains: flat ground, or one heightfield of wave tiles (rows = amplitude levels, columns = wavelengths).

Wave tile (level l, column c): h = A_l (1 + (sin(2 pi u / L_c) + sin(2 pi v / L_c)) / 2) * w(u) w(v), with
A_l = max_amplitude * l / (levels - 1), (u, v) the position inside the tile and w a taper that brings the
surface to 0 (the ground plane's height) within ``taper`` of the tile border, so tiles join without steps.
The curriculum rule is a pure function (``update_levels``) so that it can be tested on its own.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from ampbench.envs.config import TerrainConfig

TERRAINS = ("flat", "wave")
TAPER = 0.5          # m: width of the border band where a tile's waves fade to the plane height


def validate(cfg: TerrainConfig) -> None:
    """Raise ValueError on an unknown terrain name or inconsistent wave settings."""
    if cfg.name not in TERRAINS:
        raise ValueError(f"unknown terrain {cfg.name!r} (expected one of {list(TERRAINS)})")
    if cfg.name == "wave":
        if cfg.levels < 1:
            raise ValueError(f"terrain.levels must be >= 1, got {cfg.levels}")
        if cfg.columns < 1:
            raise ValueError(f"terrain.columns must be >= 1, got {cfg.columns}")
        if not (len(cfg.wavelength) == 2 and 0 < cfg.wavelength[0] <= cfg.wavelength[1]):
            raise ValueError(f"terrain.wavelength must be [min, max] with 0 < min <= max, got {cfg.wavelength}")
        if cfg.tile_size <= 2 * TAPER or cfg.resolution <= 0:
            raise ValueError(f"terrain.tile_size {cfg.tile_size} must exceed {2 * TAPER} and resolution > 0")


class WaveTerrain:
    """Geometry and parameters of the wave-tile heightfield, as torch (per world) and numpy (hfield) data."""

    def __init__(self, cfg: TerrainConfig, device: torch.device):
        validate(cfg)
        self.cfg, self.device = cfg, device
        self.levels, self.columns, self.tile = cfg.levels, cfg.columns, float(cfg.tile_size)
        lv = max(cfg.levels - 1, 1)
        self.amplitudes = torch.tensor([cfg.max_amplitude * i / lv for i in range(cfg.levels)], device=device)
        wl = np.geomspace(cfg.wavelength[0], cfg.wavelength[1], cfg.columns)
        self.wavelengths = torch.tensor(wl, dtype=torch.float32, device=device)
        # Tiles: row index = level along x, column along y; the grid is centred on the origin.
        self.extent = (self.levels * self.tile / 2, self.columns * self.tile / 2)

    def origin(self, level: torch.Tensor, column: torch.Tensor) -> torch.Tensor:
        """World xy [N, 2] of the centre of tile (level, column)."""
        x = (level.float() + 0.5) * self.tile - self.extent[0]
        y = (column.float() + 0.5) * self.tile - self.extent[1]
        return torch.stack((x, y), dim=-1)

    def tile_of(self, xy: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(level, column, inside) of the tile under each xy [N, 2]."""
        i = torch.floor((xy[:, 0] + self.extent[0]) / self.tile).long()
        j = torch.floor((xy[:, 1] + self.extent[1]) / self.tile).long()
        inside = (i >= 0) & (i < self.levels) & (j >= 0) & (j < self.columns)
        return i.clamp(0, self.levels - 1), j.clamp(0, self.columns - 1), inside

    def params_at(self, xy: torch.Tensor) -> torch.Tensor:
        """(amplitude, wavelength) [N, 2] of the terrain under each xy (zeros off the grid)."""
        i, j, inside = self.tile_of(xy)
        out = torch.stack((self.amplitudes[i], self.wavelengths[j]), dim=-1)
        return out * inside.unsqueeze(-1)

    def height_at(self, xy: torch.Tensor) -> torch.Tensor:
        """Analytic surface height [N] under each xy (0 off the grid)."""
        return self._height(xy, *self.tile_of(xy))

    def _height(self, xy, i, j, inside):
        u = xy[:, 0] + self.extent[0] - i.to(xy.dtype) * self.tile
        v = xy[:, 1] + self.extent[1] - j.to(xy.dtype) * self.tile
        amp, lam = self.amplitudes[i], self.wavelengths[j]
        k = 2 * math.pi / lam
        wave = amp * (1 + 0.5 * (torch.sin(k * u) + torch.sin(k * v)))
        return wave * _taper(u, self.tile) * _taper(v, self.tile) * inside

    def heightfield(self) -> tuple[np.ndarray, tuple[float, float, float]]:
        """Heights [nrow (y), ncol (x)] for MuJoCo's hfield and its (half x, half y, base depth) size."""
        r = self.cfg.resolution
        nx = int(round(2 * self.extent[0] / r)) + 1
        ny = int(round(2 * self.extent[1] / r)) + 1
        x = torch.linspace(-self.extent[0], self.extent[0], nx, dtype=torch.float64)
        y = torch.linspace(-self.extent[1], self.extent[1], ny, dtype=torch.float64)
        gy, gx = torch.meshgrid(y, x, indexing="ij")
        xy = torch.stack((gx.ravel(), gy.ravel()), dim=-1)
        # Nudge the far border inside the grid so the last sample row/column belongs to a tile.
        xy = xy.clamp(torch.tensor([-self.extent[0], -self.extent[1]], dtype=xy.dtype),
                      torch.tensor([self.extent[0] - 1e-9, self.extent[1] - 1e-9], dtype=xy.dtype))
        cpu = WaveTerrain(self.cfg, torch.device("cpu"))
        cpu.amplitudes, cpu.wavelengths = cpu.amplitudes.double(), cpu.wavelengths.double()
        h = cpu.height_at(xy).reshape(ny, nx).numpy()
        return h, (self.extent[0], self.extent[1], 0.1)


def _taper(u: torch.Tensor, size: float) -> torch.Tensor:
    """Smoothstep from 0 at a tile border to 1 at TAPER inside it."""
    d = torch.minimum(u, size - u).clamp(0, TAPER) / TAPER
    return d * d * (3 - 2 * d)


def update_levels(levels: torch.Tensor, score: torch.Tensor, promote: float, demote: float,
                  num_levels: int) -> torch.Tensor:
    """Curriculum rule: up one level when score >= promote, down one when score < demote, clamped."""
    up = (score >= promote).long()
    down = (score < demote).long()
    return (levels + up - down).clamp(0, num_levels - 1)


def level_distribution(levels: torch.Tensor, num_levels: int) -> torch.Tensor:
    """Share of worlds on each level [num_levels] (for logging)."""
    counts = torch.bincount(levels.long(), minlength=num_levels).float()
    return counts / max(levels.numel(), 1)
