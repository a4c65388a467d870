"""Wave terrain: heights <= max_height, strips (a walk keeps its level), MuJoCo heightfield, curriculum."""

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

from ampbench.composition.builders import build_motion_library, typed
from ampbench.composition.compose import CONFIG_DIR, compose_run
from ampbench.envs.config import BackendConfig, EnvConfig, TerrainConfig
from ampbench.envs.go2 import robot
from ampbench.envs.go2_env import build_scene
from ampbench.envs.terrain import (
    TAPER,
    WaveTerrain,
    level_distribution,
    required_length,
    update_levels,
    validate,
)

CPU = torch.device("cpu")
EXAMPLES = Path(__file__).resolve().parents[2] / "docs" / "examples" / "terrain"


def shipped_wave_configs():
    """(name, composed config) of every wave option the configs and docs ship."""
    out = []
    for f in sorted((CONFIG_DIR / "terrain").glob("*.yaml")):
        cfg = compose_run([f"terrain={f.stem}", "scale=cpu"])
        if cfg.terrain.name == "wave":
            out.append((f.stem, cfg))
    out.append(
        ("wave_5cm", compose_run([f"hydra.searchpath=[file://{EXAMPLES}]", "terrain=wave_5cm", "scale=cpu"]))
    )
    return out


SHIPPED = shipped_wave_configs()


def test_amplitudes_and_wavelengths():
    t = WaveTerrain(
        TerrainConfig(name="wave", levels=4, max_height=0.06, wavelength=[0.5, 2.0], columns=3), CPU
    )
    torch.testing.assert_close(t.amplitudes, torch.tensor([0.0, 0.01, 0.02, 0.03]))  # A_l = (H / 2) l / 3
    torch.testing.assert_close(t.wavelengths, torch.tensor([0.5, 1.0, 2.0]))


def test_height_formula_and_strip_layout():
    cfg = TerrainConfig(
        name="wave",
        levels=3,
        columns=2,
        max_height=0.04,
        wavelength=[1.0, 2.0],
        tile_size=4.0,
        strip_length=20.0,
    )
    t = WaveTerrain(cfg, CPU)
    t.amplitudes, t.wavelengths = t.amplitudes.double(), t.wavelengths.double()
    assert t.extent == (10.0, 12.0)  # 20 m along x; 3 levels x 2 columns x 4 m across y
    # Strip (level 2, column 1) is row 5: y in [8, 12]; the point u = 11.25 (x = 1.25), v = 2.0 (y = 10).
    xy = torch.tensor([[1.25, 10.0]], dtype=torch.float64)
    expect = 0.02 * (1 + 0.5 * (math.sin(2 * math.pi * 11.25 / 2.0) + math.sin(2 * math.pi * 2.0 / 2.0)))
    assert float(t.height_at(xy)) == pytest.approx(expect, abs=1e-8)  # A held as float32
    torch.testing.assert_close(t.params_at(xy), torch.tensor([[0.02, 2.0]], dtype=torch.float64))
    lv, col, _ = t.tile_of(torch.tensor([[0.0, -11.0], [0.0, -5.0], [0.0, -3.0]]))  # rows 0, 1, 2
    assert lv.tolist() == [0, 0, 1] and col.tolist() == [0, 1, 0]  # a level is a band of `columns` strips
    assert float(t.height_at(torch.tensor([[100.0, 0.0]], dtype=torch.float64))) == 0.0  # off the grid: plane
    assert t.params_at(torch.tensor([[100.0, 0.0]], dtype=torch.float64)).tolist() == [[0.0, 0.0]]


@pytest.mark.parametrize("name, cfg", SHIPPED, ids=[n for n, _ in SHIPPED])
def test_shipped_heightfield_within_max_height(name, cfg):
    terrain = typed(cfg.terrain)
    heights, _size = WaveTerrain(terrain, CPU).heightfield()
    assert heights.min() >= 0.0
    assert heights.max() <= terrain.max_height + 1e-6
    assert heights.max() >= 0.95 * terrain.max_height  # the top level does reach it


def _fastest_command(cfg) -> float:
    """The env's top command speed: the clips' fastest plus the margin, else env.command_range."""
    speeds = build_motion_library(cfg, CPU).clip_speeds if cfg.env.name == "go2" else []
    return max(max(speeds, default=0.0) + cfg.env.command_margin, cfg.env.command_range[1])


@pytest.mark.parametrize("name, cfg", SHIPPED, ids=[n for n, _ in SHIPPED])
def test_straight_walk_stays_on_its_level_and_the_heightfield(name, cfg):
    """From every corner of every strip's spawn band, walk at the top speed for the longest episode."""
    t = WaveTerrain(typed(cfg.terrain), CPU)
    speed, seconds = _fastest_command(cfg), cfg.env.max_episode_steps * robot.CONTROL_DT
    level, column = (
        g.ravel() for g in torch.meshgrid(torch.arange(t.levels), torch.arange(t.columns), indexing="ij")
    )
    j = t.cfg.spawn_jitter
    for corner in ([-j, -j], [-j, j], [j, -j], [j, j], [0.0, 0.0]):
        start = t.origin(level, column) + torch.tensor(corner)
        for time in np.linspace(0.0, seconds, 301):
            xy = start + torch.tensor([speed * time, 0.0])
            lv, col, inside = t.tile_of(xy)
            assert inside.all() and (lv == level).all() and (col == column).all(), (corner, time)
            u = xy[:, 0] + t.extent[0]
            assert ((u >= TAPER) & (u <= t.length - TAPER)).all()  # on full waves, not the border fade


def test_too_short_strip_is_refused():
    t = WaveTerrain(TerrainConfig(name="wave", strip_length=20.0), CPU)
    t.check_reach(0.5, 30.0)  # 2 (0.5 + 0.5 + 1) + 15 = 19 m fits in 20
    with pytest.raises(ValueError, match="strip_length 20.0 m is too short"):
        t.check_reach(1.6, 30.0)
    assert required_length(1.6, 30.0, 1.0) == pytest.approx(52.0)


def test_heightfield_matches_analytic_height():
    cfg = TerrainConfig(name="wave", levels=2, columns=2, strip_length=12.0, max_height=0.04)
    m, wave = build_scene(cfg, BackendConfig(), CPU)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    gen = torch.Generator().manual_seed(0)
    xy = (torch.rand(100, 2, generator=gen) * 2 - 1) * torch.tensor(wave.extent)
    gid = np.zeros(1, np.int32)
    ray = [
        1.0 - mujoco.mj_ray(m, d, np.array([x, y, 1.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1, gid)
        for x, y in xy.tolist()
    ]
    # Bilinear sampling at 5 cm of waves >= 0.4 m long: within 2 mm of the analytic surface.
    np.testing.assert_allclose(ray, wave.height_at(xy).numpy(), atol=2e-3)
    assert 0.02 < max(ray) <= 0.04 + 1e-3


def test_curriculum_promotes_at_60_not_59_percent():
    # score = the episode's tracking reward sum / max_episode_steps, the share of its maximum (1 a step)
    levels = torch.tensor([0, 0, 0, 3, 5, 2])
    score = torch.tensor([0.59, 0.6, 0.9, 0.1, 0.95, 0.3])
    out = update_levels(levels, score, promote=0.6, demote=0.3, num_levels=6)
    assert out.tolist() == [
        0,
        1,
        1,
        2,
        5,
        2,
    ]  # 0.59 stays, 0.6 moves up; 0.3 is not below the demote threshold


def test_curriculum_never_demotes_with_zero_threshold():
    out = update_levels(torch.tensor([1, 2]), torch.tensor([0.0, 0.0]), promote=0.6, demote=0.0, num_levels=4)
    assert out.tolist() == [1, 2]


def test_level_distribution():
    torch.testing.assert_close(
        level_distribution(torch.tensor([0, 1, 1, 3]), 4), torch.tensor([0.25, 0.5, 0, 0.25])
    )


@pytest.mark.parametrize(
    "cfg, msg",
    [
        (TerrainConfig(name="hills"), "unknown terrain 'hills'"),
        (TerrainConfig(name="wave", wavelength=[2.0, 1.0]), "terrain.wavelength"),
        (TerrainConfig(name="wave", levels=0), "terrain.levels"),
        (TerrainConfig(name="wave", tile_size=2.5), "terrain.tile_size 2.5 must be >= 3.0"),
        (TerrainConfig(name="wave", max_height=-0.01), "terrain.max_height"),
    ],
)
def test_bad_terrain_config(cfg, msg):
    with pytest.raises(ValueError, match=msg):
        validate(cfg)


def test_go2_env_refuses_a_strip_its_episodes_could_leave():
    from ampbench.envs.go2_env import Go2Env

    # no clips: env.command_range tops at 1.6 m/s; 1000 steps of 0.03 s need 2 (0.5 + 0.5 + 1) + 48 = 52 m
    with pytest.raises(ValueError, match="strip_length 40.0 m is too short"):
        Go2Env(EnvConfig(), TerrainConfig(name="wave", strip_length=40.0), BackendConfig(threads=1), 1)
    env = Go2Env(
        EnvConfig(max_episode_steps=500),
        TerrainConfig(name="wave", strip_length=40.0),
        BackendConfig(threads=1),
        1,
    )  # 15 s at 1.6 m/s: 28 m fit
    assert env.terrain.length == 40.0
