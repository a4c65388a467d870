"""Seed ranges, sweep expansion and config validation (typed schemas)."""

import pytest

from ampbench.compose import compose_run, expand_ranges, split_sweeps
from ampbench.errors import UserError


def test_seed_range_is_inclusive():
    assert expand_ranges(["seed=0..4", "algo=sac"]) == ["seed=0,1,2,3,4", "algo=sac"]
    assert expand_ranges(["seed=3..3"]) == ["seed=3"]


@pytest.mark.parametrize("bad, needle", [("seed=5..1", "start 5 is greater than end 1"),
                                         ("seed=a..b", "needs integers"), ("seed=1..x", "needs integers")])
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
    assert (cfg.algo.batch_size, cfg.algo.n_step, cfg.algo.tau, cfg.algo.updates_per_step) == (16384, 3, 0.05, 8)
    assert cfg.algo.actor.hidden == [1024, 512] and cfg.algo.actor.activation == "gelu"
    assert cfg.algo.amp.enabled and cfg.algo.amp.lambda_amp == 0.1 and cfg.algo.amp.batch_size == 8192
    assert (cfg.env.name, cfg.terrain.name, cfg.motion.name) == ("go2", "flat", "walk_trot")


def test_cpu_scale_shrinks_the_run():
    paper, cpu = compose_run(["scale=full"]), compose_run(["scale=cpu"])
    assert cpu.scale == "cpu" and paper.scale == "full"
    assert cpu.algo.batch_size < paper.algo.batch_size


@pytest.mark.parametrize("bad, needle", [
    (["algo.nosuchkey=1"], "nosuchkey"),
    (["algo.batch_size=abc"], "abc"),
    (["algo=nosuchalgo"], "algo/nosuchalgo"),
    (["terrain=moon"], "terrain/moon"),
    (["nosuchkey=1"], "nosuchkey"),
    (["seed=x"], "seed=x"),
])
def test_config_errors_name_the_bad_value(bad, needle):
    with pytest.raises(UserError, match=needle) as e:
        compose_run(bad)
    assert "\n" not in str(e.value)
