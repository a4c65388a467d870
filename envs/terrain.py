"""Terrains: flat ground, or one heightfield of wave strips (one band of strips per curriculum level).

Layout. Each (level l, column c) is a strip ``strip_length`` long along +x (the walking direction)
and ``tile_size`` wide along y; strips lie side by side across y in level-major order (row
r = l * columns + c), so a level is one band of ``columns`` strips and walking forward never changes
the level. A robot spawns near the strip's -x end (``origin``); ``check_reach`` makes sure that a
straight walk at the fastest command for a whole episode ends before the strip's far end.

Height of strip (l, c) at (u, v), the position inside the strip (u along x, v along y):

    h = A_l (1 + (sin(2 pi u / L_c) + sin(2 pi v / L_c)) / 2) * w(u) w(v),
    A_l = (max_height / 2) * l / (levels - 1),

L_c the column's wavelength (log-spaced over ``wavelength``) and w a smoothstep taper to 0 (the
ground plane's height) within TAPER of the strip border, so strips join without steps. The wave
factor lies in [0, 2 A_l], so the surface stays within [0, max_height]: ``max_height`` is the
paper's "maximum undulation height of 3 cm", read as highest minus lowest point (its figure
captions say "amplitude", which would allow 6 cm peak to trough: docs/reproducing.md).
The curriculum rule is a pure function (``update_levels``) so that it can be tested on its own.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from ampbench.envs.config import TerrainConfig
from ampbench.envs.surface_planes import CONTACTS

TERRAINS = ("flat", "wave", "author")  # author: envs/terrain_author.py
TAPER = 0.5  # m: width of the border band where a strip's waves fade to the plane height
SPAWN_MARGIN = 0.5  # m: full-wave ground kept between the spawn band or the walk's end and the taper


def validate(cfg: TerrainConfig) -> None:
    """Raise ValueError on an unknown terrain name or inconsistent wave settings."""
    if cfg.name not in TERRAINS:
        raise ValueError(f"unknown terrain {cfg.name!r} (expected one of {list(TERRAINS)})")
    if cfg.contact not in CONTACTS:
        raise ValueError(f"unknown terrain.contact {cfg.contact!r} (expected one of {list(CONTACTS)})")
    if cfg.name == "wave":
        if cfg.levels < 1:
            raise ValueError(f"terrain.levels must be >= 1, got {cfg.levels}")
        if cfg.columns < 1:
            raise ValueError(f"terrain.columns must be >= 1, got {cfg.columns}")
        if not cfg.max_height >= 0:
            raise ValueError(f"terrain.max_height must be >= 0, got {cfg.max_height}")
        if not (len(cfg.wavelength) == 2 and 0 < cfg.wavelength[0] <= cfg.wavelength[1]):
            raise ValueError(
                f"terrain.wavelength must be [min, max] with 0 < min <= max, got {cfg.wavelength}"
            )
        if cfg.spawn_jitter < 0 or cfg.resolution <= 0:
            raise ValueError(
                f"terrain.spawn_jitter {cfg.spawn_jitter} must be >= 0 and resolution {cfg.resolution} > 0"
            )
        if cfg.tile_size < 2 * (TAPER + cfg.spawn_jitter):
            raise ValueError(
                f"terrain.tile_size {cfg.tile_size} must be >= {2 * (TAPER + cfg.spawn_jitter)} "
                f"(spawn jitter {cfg.spawn_jitter} m on both sides plus the {TAPER} m taper)"
            )
        if cfg.strip_length < required_length(0.0, 0.0, cfg.spawn_jitter):
            raise ValueError(
                f"terrain.strip_length {cfg.strip_length} must be >= "
                f"{required_length(0.0, 0.0, cfg.spawn_jitter)}"
            )


def required_length(max_speed: float, seconds: float, jitter: float) -> float:
    """Strip length (m) that holds a spawn band of +-jitter and a straight walk of max_speed x seconds."""
    return 2 * (TAPER + SPAWN_MARGIN + jitter) + abs(max_speed) * seconds


class WaveTerrain:
    """Geometry and parameters of the wave-strip heightfield, as torch (per world) and numpy (hfield) data."""

    def __init__(self, cfg: TerrainConfig, device: torch.device):
        validate(cfg)
        self.cfg, self.device = cfg, device
        self.levels, self.columns = cfg.levels, cfg.columns
        self.width, self.length = float(cfg.tile_size), float(cfg.strip_length)
        lv = max(cfg.levels - 1, 1)
        self.amplitudes = torch.tensor(
            [0.5 * cfg.max_height * i / lv for i in range(cfg.levels)], device=device
        )
        wl = np.geomspace(cfg.wavelength[0], cfg.wavelength[1], cfg.columns)
        self.wavelengths = torch.tensor(wl, dtype=torch.float32, device=device)
        # Half sizes (x, y) of the grid, centred on the origin.
        self.extent = (self.length / 2, self.levels * self.columns * self.width / 2)
        self.spawn_x = -self.extent[0] + TAPER + SPAWN_MARGIN + cfg.spawn_jitter

    def check_reach(self, max_speed: float, seconds: float) -> None:
        """Raise ValueError when a straight walk at max_speed for seconds could leave a strip."""
        need = required_length(max_speed, seconds, self.cfg.spawn_jitter)
        if self.length < need:
            raise ValueError(
                f"terrain.strip_length {self.length} m is too short: a {seconds:.1f} s episode at "
                f"{max_speed:.2f} m/s with spawn jitter {self.cfg.spawn_jitter} m needs {need:.1f} m"
            )

    def origin(self, level: torch.Tensor, column: torch.Tensor) -> torch.Tensor:
        """World xy [N, 2] of the spawn point of strip (level, column): near its -x end, centred across."""
        row = level * self.columns + column
        y = (row.float() + 0.5) * self.width - self.extent[1]
        return torch.stack((torch.full_like(y, self.spawn_x), y), dim=-1)

    def tile_of(self, xy: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(level, column, inside) of the strip under each xy [N, 2]."""
        u = xy[:, 0] + self.extent[0]
        row = torch.floor((xy[:, 1] + self.extent[1]) / self.width).long()
        inside = (u >= 0) & (u < self.length) & (row >= 0) & (row < self.levels * self.columns)
        row = row.clamp(0, self.levels * self.columns - 1)
        return row // self.columns, row % self.columns, inside

    def params_at(self, xy: torch.Tensor) -> torch.Tensor:
        """(amplitude A_l, wavelength) [N, 2] of the terrain under each xy (zeros off the grid)."""
        i, j, inside = self.tile_of(xy)
        out = torch.stack((self.amplitudes[i], self.wavelengths[j]), dim=-1)
        return out * inside.unsqueeze(-1)

    def height_at(self, xy: torch.Tensor) -> torch.Tensor:
        """Analytic surface height [N] under each xy (0 off the grid)."""
        return self._height(xy, *self.tile_of(xy))

    def _height(self, xy, i, j, inside):
        u = xy[:, 0] + self.extent[0]
        v = xy[:, 1] + self.extent[1] - (i * self.columns + j).to(xy.dtype) * self.width
        amp, lam = self.amplitudes[i], self.wavelengths[j]
        k = 2 * math.pi / lam
        wave = amp * (1 + 0.5 * (torch.sin(k * u) + torch.sin(k * v)))
        return wave * _taper(u, self.length) * _taper(v, self.width) * inside

    def heightfield(self) -> tuple[np.ndarray, tuple[float, float, float]]:
        """Heights [nrow (y), ncol (x)] for MuJoCo's hfield and its (half x, half y, base depth) size."""
        r = self.cfg.resolution
        nx = int(round(2 * self.extent[0] / r)) + 1
        ny = int(round(2 * self.extent[1] / r)) + 1
        x = torch.linspace(-self.extent[0], self.extent[0], nx, dtype=torch.float64)
        y = torch.linspace(-self.extent[1], self.extent[1], ny, dtype=torch.float64)
        gy, gx = torch.meshgrid(y, x, indexing="ij")
        xy = torch.stack((gx.ravel(), gy.ravel()), dim=-1)
        # Nudge the far border inside the grid so the last sample row/column belongs to a strip.
        xy = xy.clamp(
            torch.tensor([-self.extent[0], -self.extent[1]], dtype=xy.dtype),
            torch.tensor([self.extent[0] - 1e-9, self.extent[1] - 1e-9], dtype=xy.dtype),
        )
        cpu = WaveTerrain(self.cfg, torch.device("cpu"))
        cpu.amplitudes, cpu.wavelengths = cpu.amplitudes.double(), cpu.wavelengths.double()
        h = cpu.height_at(xy).reshape(ny, nx).numpy()
        return h, (self.extent[0], self.extent[1], 0.1)


def _taper(u: torch.Tensor, size: float) -> torch.Tensor:
    """Smoothstep from 0 at a strip border to 1 at TAPER inside it."""
    d = torch.minimum(u, size - u).clamp(0, TAPER) / TAPER
    return d * d * (3 - 2 * d)


def update_levels(
    levels: torch.Tensor, score: torch.Tensor, promote: float, demote: float, num_levels: int
) -> torch.Tensor:
    """Curriculum rule: up one level when score >= promote, down one when score < demote, clamped."""
    up = (score >= promote).long()
    down = (score < demote).long()
    return (levels + up - down).clamp(0, num_levels - 1)


def level_distribution(levels: torch.Tensor, num_levels: int) -> torch.Tensor:
    """Share of worlds on each level [num_levels] (for logging)."""
    counts = torch.bincount(levels.long(), minlength=num_levels).float()
    return counts / max(levels.numel(), 1)
