"""preset=author_code: it composes, differs from preset=default exactly by docs/reproducing.md's
table (each row traced to the author's file and key), adds exactly the terrain table's rows on
terrain=author (233 policy inputs), and a tiny CPU run of it trains."""

import csv
import re

import torch
from omegaconf import OmegaConf

from ampbench.composition.builders import build_env
from ampbench.composition.compose import compose_run
from tests.conftest import REPO
from tests.platform.test_preset import _flat, _yaml_text


def documented_settings(table: str = "author-code-settings") -> dict[str, str]:
    text = (REPO / "docs" / "reproducing.md").read_text()
    block = re.search(rf"<!-- {table}:.*?-->(.*?)<!-- /{table} -->", text, re.S)
    assert block, f"docs/reproducing.md lost its {table} table"
    out = {}
    for line in block.group(1).splitlines():
        cells = [c.strip().strip("`") for c in line.strip().strip("|").split("|")]
        if len(cells) < 3 or cells[0] in ("key", "") or set(cells[0]) <= {"-"}:
            continue
        assert cells[2], f"{cells[0]} has no source"
        out[cells[0]] = cells[1]
    return out


def test_author_code_differs_from_default_exactly_by_the_documented_table():
    base = ["algo=sac_amp", "terrain=flat", "scale=full"]
    default = _flat(OmegaConf.to_container(compose_run(base + ["preset=default"])))
    author = _flat(OmegaConf.to_container(compose_run(base + ["preset=author_code"])))
    diff = {
        k: _yaml_text(author.get(k))
        for k in default.keys() | author.keys()
        if default.get(k) != author.get(k)
    }
    assert diff.pop("preset") == "author_code"
    assert diff == documented_settings()


def test_author_code_on_author_terrain_adds_exactly_the_documented_terrain_rows():
    base = ["preset=author_code", "algo=sac_amp", "scale=full"]
    flat = _flat(OmegaConf.to_container(compose_run(base + ["terrain=flat"])))
    author = _flat(OmegaConf.to_container(compose_run(base + ["terrain=author"])))
    diff = {
        k: _yaml_text(author.get(k))
        for k in flat.keys() | author.keys()
        if flat.get(k) != author.get(k) and not k.startswith("terrain.")
    }
    assert diff == documented_settings("author-code-terrain-settings")


def test_author_code_on_author_terrain_policy_sees_233_inputs():
    cfg = compose_run(["preset=author_code", "terrain=author", "scale=cpu", "backend=mujoco"])
    env = build_env(cfg, torch.device("cpu"), n=2, seed=0)
    assert env.observation_spec["observation"].shape == (2, 46 + 17 * 11)
    assert env.command_range == (0.3, 1.0)
    obs = env.reset()["observation"]
    assert obs.shape == (2, 233) and torch.isfinite(obs).all()


def test_author_code_keeps_the_scale_groups_sizes():
    cfg, scale = compose_run(["preset=author_code", "scale=cpu"]), compose_run(["scale=cpu"])
    assert cfg.env.num_envs == scale.env.num_envs == 32 and cfg.algo.batch_size == 512
    assert cfg.algo.collect_steps == 24


def test_tiny_cpu_run_trains(cli, tmp_path):
    args = [
        "run",
        "preset=author_code",
        "scale=cpu",
        "env.num_envs=4",
        "algo.warmup_steps=24",
        "algo.batch_size=64",
        "algo.amp.batch_size=64",
        "algo.actor.hidden=[32,32]",
        "algo.critic.hidden=[32,32]",
        "algo.amp.discriminator.hidden=[32,32]",
        "algo.amp.expert_transitions=2000",
        "replay.capacity=5000",
        "total_env_steps=384",
        "log.interval=24",
        "log.checkpoint_interval=48",
        "experiment=ac",
        "--quiet",
    ]
    cli(*args, cwd=tmp_path)
    rows = list(csv.DictReader(open(tmp_path / "runs" / "ac" / "seed=0" / "metrics.csv")))
    assert [int(r["step"]) for r in rows] == [24, 48, 72, 96]  # 24 vectorised steps per iteration
    last = rows[-1]
    for key in ("loss_actor", "loss_qvalue", "loss_amp", "loss_head"):  # updates ran, BCE head reg on
        assert last[key] != "" and abs(float(last[key])) > 0
    # reward = 0.4 style + 0.6 sigmoid(z(task)): bounded by 0.4 x 9.21 + 0.6
    assert 0 < float(last["reward"]) < 0.4 * 9.22 + 0.6
