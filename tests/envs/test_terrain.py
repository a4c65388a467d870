"""Wave terrain geometry against MuJoCo's heightfield, and the curriculum rule."""

import math

import mujoco
import numpy as np
import pytest
import torch

from ampbench.envs.config import BackendConfig, TerrainConfig
from ampbench.envs.go2_env import build_scene
from ampbench.envs.terrain import WaveTerrain, level_distribution, update_levels, validate

CPU = torch.device("cpu")


def test_amplitudes_and_wavelengths():
    t = WaveTerrain(TerrainConfig(name="wave", levels=4, max_amplitude=0.03, wavelength=[0.5, 2.0], columns=3), CPU)
    torch.testing.assert_close(t.amplitudes, torch.tensor([0.0, 0.01, 0.02, 0.03]))
    torch.testing.assert_close(t.wavelengths, torch.tensor([0.5, 1.0, 2.0]))


def test_height_formula_at_a_tile_point():
    cfg = TerrainConfig(name="wave", levels=3, max_amplitude=0.02, wavelength=[1.0, 1.0], columns=1, tile_size=4.0)
    t = WaveTerrain(cfg, CPU)
    # Tile (level 2, column 0) spans x in [2, 6], y in [-2, 2]; point at u = 1.25, v = 2.0 (both away from the taper).
    xy = torch.tensor([[3.25, 0.0]], dtype=torch.float64)
    t.amplitudes, t.wavelengths = t.amplitudes.double(), t.wavelengths.double()
    expect = 0.02 * (1 + 0.5 * (math.sin(2 * math.pi * 1.25) + math.sin(2 * math.pi * 2.0)))
    assert float(t.height_at(xy)) == pytest.approx(expect, abs=1e-8)
    torch.testing.assert_close(t.params_at(xy), torch.tensor([[0.02, 1.0]], dtype=torch.float64))
    assert float(t.height_at(torch.tensor([[100.0, 0.0]], dtype=torch.float64))) == 0.0   # off the grid: plane
    assert t.params_at(torch.tensor([[100.0, 0.0]], dtype=torch.float64)).tolist() == [[0.0, 0.0]]


def test_heightfield_matches_analytic_height():
    cfg = TerrainConfig(name="wave", tile_size=4.0)
    m, wave = build_scene(cfg, BackendConfig(), CPU)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    gen = torch.Generator().manual_seed(0)
    xy = (torch.rand(100, 2, generator=gen) * 2 - 1) * torch.tensor(wave.extent)
    gid = np.zeros(1, np.int32)
    ray = [1.0 - mujoco.mj_ray(m, d, np.array([x, y, 1.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1, gid)
           for x, y in xy.tolist()]
    # Bilinear sampling at 5 cm of waves >= 0.4 m long: within 2 mm of the analytic surface.
    np.testing.assert_allclose(ray, wave.height_at(xy).numpy(), atol=2e-3)
    assert max(ray) > 0.02


def test_curriculum_moves_up_exactly_at_threshold():
    levels = torch.tensor([0, 0, 0, 3, 5, 2])
    score = torch.tensor([0.5999, 0.6, 0.9, 0.1, 0.95, 0.3])
    out = update_levels(levels, score, promote=0.6, demote=0.3, num_levels=6)
    assert out.tolist() == [0, 1, 1, 2, 5, 2]    # 0.3 is not below the demote threshold


def test_curriculum_never_demotes_with_zero_threshold():
    out = update_levels(torch.tensor([1, 2]), torch.tensor([0.0, 0.0]), promote=0.6, demote=0.0, num_levels=4)
    assert out.tolist() == [1, 2]


def test_level_distribution():
    torch.testing.assert_close(level_distribution(torch.tensor([0, 1, 1, 3]), 4), torch.tensor([0.25, 0.5, 0, 0.25]))


@pytest.mark.parametrize("cfg, msg", [
    (TerrainConfig(name="hills"), "unknown terrain 'hills'"),
    (TerrainConfig(name="wave", wavelength=[2.0, 1.0]), "terrain.wavelength"),
    (TerrainConfig(name="wave", levels=0), "terrain.levels"),
])
def test_bad_terrain_config(cfg, msg):
    with pytest.raises(ValueError, match=msg):
        validate(cfg)
