"""`ampbench eval` of a tiny wave run: the rollout's level, terrain parameters recorded under the robot."""

import numpy as np
import pytest
from omegaconf import OmegaConf

from ampbench.core.errors import UserError
from ampbench.composition.evaluate import evaluate_run, terrain_cell
from tests.conftest import GO2_TINY_SAC_AMP

# A tiny but real AMP+SAC wave run on the CPU (seconds), and a short eval schedule (0.6 s).
TINY_WAVE = [*GO2_TINY_SAC_AMP, "terrain=wave", "eval.schedule=[[0.5,0.6]]", "experiment=w"]


@pytest.fixture(scope="module")
def wave_run(tmp_path_factory):
    from tests.conftest import run_cli

    root = tmp_path_factory.mktemp("evalwave")
    run_cli("run", *TINY_WAVE, cwd=root)
    return root / "runs" / "w" / "seed=0"


@pytest.mark.slow
def test_eval_of_a_wave_run_defaults_to_the_top_level(cli, wave_run):
    cli("eval", str(wave_run), cwd=wave_run)
    rec = np.load(wave_run / "eval.npz")
    top = 0.5 * 0.03  # A of the top level: half the 3 cm max_height
    assert len(rec["terrain_amplitude"]) == 20  # 0.6 s at 0.03 s per control step
    np.testing.assert_allclose(rec["terrain_amplitude"], top, rtol=1e-6)
    assert (rec["terrain_level"] == 5).all() and (rec["terrain_column"] == 0).all()
    np.testing.assert_allclose(rec["terrain_wavelength"], 0.4, rtol=1e-6)  # column 0: the shortest waves
    assert rec["terrain_cell"].tolist() == [5, 0] and str(rec["terrain_name"]) == "wave"


@pytest.mark.slow
def test_eval_on_level_zero_records_zero_amplitude(wave_run, tmp_path):
    out = evaluate_run(wave_run, tmp_path / "e.npz", ["eval.terrain_level=0", "eval.terrain_column=3"])
    rec = np.load(out)
    assert (rec["terrain_amplitude"] == 0).all() and (rec["terrain_level"] == 0).all()
    np.testing.assert_allclose(rec["terrain_wavelength"], 2.0, rtol=1e-6)  # column 3 of 4: 2 m waves


@pytest.mark.slow
@pytest.mark.parametrize(
    "override, msg",
    [
        ("eval.terrain_level=6", "eval.terrain_level=6: the terrain has levels 0..5"),
        ("eval.terrain_column=-1", "eval.terrain_column=-1"),
        ("algo.lr=1", "eval.* overrides only"),
    ],
)
def test_bad_eval_cell_is_refused(wave_run, tmp_path, override, msg):
    with pytest.raises(UserError, match=msg):
        evaluate_run(wave_run, tmp_path / "x.npz", [override])
    assert not (tmp_path / "x.npz").exists()


def test_flat_runs_have_only_level_zero():
    cfg = OmegaConf.create({"eval": {"terrain_level": None, "terrain_column": None}})
    assert terrain_cell(cfg, None) is None
    cfg.eval.terrain_level = 0
    assert terrain_cell(cfg, None) is None
    cfg.eval.terrain_level = 2
    with pytest.raises(UserError, match="eval.terrain_level=2: the run trained on flat ground"):
        terrain_cell(cfg, None)
