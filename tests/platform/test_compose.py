"""Seed ranges, sweep expansion and config validation (typed schemas)."""

import json

import pytest

from ampbench.composition.compose import compose_run, expand_ranges, override_files, split_sweeps
from ampbench.core.errors import UserError


def test_seed_range_is_inclusive():
    assert expand_ranges(["seed=0..4", "algo=sac"]) == ["seed=0,1,2,3,4", "algo=sac"]
    assert expand_ranges(["seed=3..3"]) == ["seed=3"]


@pytest.mark.parametrize(
    "bad, needle",
    [
        ("seed=5..1", "start 5 is greater than end 1"),
        ("seed=a..b", "needs integers"),
        ("seed=1..x", "needs integers"),
    ],
)
def test_bad_seed_ranges(bad, needle):
    with pytest.raises(UserError, match=needle):
        expand_ranges([bad])


def test_sweeps_expand_to_the_cartesian_product():
    fixed, keys, jobs = split_sweeps(["seed=0,3,7", "algo=sac,ppo", "total_env_steps=10"])
    assert fixed == ["total_env_steps=10"]
    assert keys == ["seed", "algo"]
    assert len(jobs) == 6
    assert ["total_env_steps=10", "seed=7", "algo=ppo"] in jobs


def test_defaults_are_the_papers_amp_sac():
    cfg = compose_run(["scale=full"])
    assert cfg.algo.name == "sac_amp"
    assert (cfg.algo.batch_size, cfg.algo.n_step, cfg.algo.tau, cfg.algo.updates_per_step) == (
        16384,
        3,
        0.05,
        8,
    )
    assert cfg.algo.actor.hidden == [1024, 512] and cfg.algo.actor.activation == "gelu"
    assert cfg.algo.amp.enabled and cfg.algo.amp.lambda_amp == 0.1 and cfg.algo.amp.batch_size == 8192
    assert (cfg.env.name, cfg.terrain.name, cfg.motion.name) == ("go2", "flat", "walk_trot")


def test_cpu_scale_shrinks_the_run():
    paper, cpu = compose_run(["scale=full"]), compose_run(["scale=cpu"])
    assert cpu.scale == "cpu" and paper.scale == "full"
    assert cpu.algo.batch_size < paper.algo.batch_size


@pytest.mark.parametrize(
    "bad, needle",
    [
        (["algo.nosuchkey=1"], "nosuchkey"),
        (["algo.batch_size=abc"], "abc"),
        (["algo=nosuchalgo"], "algo/nosuchalgo"),
        (["terrain=moon"], "terrain/moon"),
        (["nosuchkey=1"], "nosuchkey"),
        (["seed=x"], "seed=x"),
    ],
)
def test_config_errors_name_the_bad_value(bad, needle):
    with pytest.raises(UserError, match=needle) as e:
        compose_run(bad)
    assert "\n" not in str(e.value)


# env.num_envs and replay.capacity of every learner x scale before they had one home each
# (algo.num_envs / algo.replay_capacity, read through builders.num_envs and the replay yamls'
# ${oc.select:algo.replay_capacity,1000000}): (worlds, replay capacity)
OLD_SIZES = {
    ("sac_amp", "full"): (4096, 10_000_000),
    ("sac_amp", "cpu"): (32, 100_000),  # 16 worlds until issue 30 (same 3 000 updates)
    ("ppo_amp", "full"): (4096, 1_000_000),
    ("ppo_amp", "cpu"): (16, 1_000_000),
    ("sac", "full"): (4, 100_000),
    ("sac", "cpu"): (4, 100_000),
    ("ppo", "full"): (8, 1_000_000),
    ("ppo", "cpu"): (8, 1_000_000),
}


@pytest.mark.parametrize(
    "algo, scale, replay",
    [(a, s, "uniform") for a, s in sorted(OLD_SIZES)]
    + [("sac_amp", s, r) for s in ("full", "cpu") for r in ("prioritized", "recent")],
)
def test_sizes_of_every_learner_and_scale_are_the_old_ones(algo, scale, replay):
    cfg = compose_run([f"algo={algo}", f"scale={scale}", f"replay={replay}"])
    assert (cfg.env.num_envs, cfg.replay.capacity) == OLD_SIZES[algo, scale]
    assert "num_envs" not in cfg.algo and "replay_capacity" not in cfg.algo


@pytest.mark.parametrize("algo", ["sac_amp", "ppo_amp"])
def test_moved_keys_fail_naming_their_new_key(algo):
    for old, new in [
        ("algo.num_envs=8", "env.num_envs=8"),
        ("algo.replay_capacity=500", "replay.capacity=500"),
    ]:
        with pytest.raises(UserError, match=f"^{old.split('=')[0]}: no such config key .*{new}") as e:
            compose_run([f"algo={algo}", old])
        assert "\n" not in str(e.value)


def test_run_with_an_old_key_exits_2_in_one_line_and_writes_nothing(cli, tmp_path):
    proc = cli("run", "algo.num_envs=4", cwd=tmp_path, check=False)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "ampbench: error: algo.num_envs: no such config key (it is env.num_envs now: env.num_envs=4)"
    ]
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(
    "overrides, files",
    [
        (["scale=full"], ["algo_overrides/sac_amp.yaml"]),
        (["scale=cpu"], ["algo_overrides/sac_amp.yaml", "scale_overrides/cpu_sac_amp.yaml"]),
        (["scale=cpu", "algo=sac", "env=gym"], ["algo_overrides/sac.yaml"]),
        (
            ["scale=full", "terrain=wave"],
            ["algo_overrides/sac_amp.yaml", "terrain_overrides/wave_sac_amp.yaml"],
        ),
        (
            ["scale=full", "terrain=wave_curriculum"],  # its file extends wave's: the values' file
            ["algo_overrides/sac_amp.yaml", "terrain_overrides/wave_sac_amp.yaml"],
        ),
        (["scale=full", "terrain=wave", "algo=ppo_amp"], ["algo_overrides/ppo_amp.yaml"]),
        (
            ["scale=cpu", "preset=author_code", "terrain=author"],
            [
                "algo_overrides/sac_amp.yaml",
                "scale_overrides/cpu_sac_amp.yaml",
                "preset_overrides/author_code_sac_amp.yaml",
                "preset_terrain_overrides/author_code_author.yaml",
            ],
        ),
    ],
)
def test_override_files_names_the_files_a_job_applied(overrides, files):
    assert override_files(overrides) == files


@pytest.mark.parametrize("algo", ["sac_amp", "ppo_amp"])  # the learners with terrain x algo settings
@pytest.mark.parametrize("preset", ["default", "paper", "author_code"])
def test_wave_curriculum_composes_as_wave(algo, preset):
    """terrain_overrides/wave_sac_amp.yaml serves both names (wave_curriculum's file extends it)."""
    from omegaconf import OmegaConf

    wave, curriculum = (
        compose_run(["scale=full", f"algo={algo}", f"preset={preset}", f"terrain={t}"])
        for t in ("wave", "wave_curriculum")
    )
    assert OmegaConf.to_container(wave) == OmegaConf.to_container(curriculum)
    assert wave.algo.amp.updates_per_iteration == {"sac_amp": 4, "ppo_amp": 20}[algo]


def test_cfg_job_and_meta_json_list_the_override_files(cli, tmp_path, pendulum_sac):
    shown = cli("run", "--cfg", "job", "scale=cpu", "terrain=wave", cwd=tmp_path).stdout
    assert (
        "# override files applied: algo_overrides/sac_amp.yaml, scale_overrides/cpu_sac_amp.yaml, "
        "terrain_overrides/wave_sac_amp.yaml\n"
    ) in shown
    cli("run", *pendulum_sac, "experiment=files", cwd=tmp_path)
    meta = json.loads((tmp_path / "runs/files/seed=0/meta.json").read_text())
    assert meta["override_files"] == ["algo_overrides/sac.yaml"]
