"""preset=paper vs preset=default: the composed configs differ exactly by docs/reproducing.md's table."""

import re

import pytest
from omegaconf import OmegaConf

from ampbench.composition.compose import compose_run
from tests.conftest import REPO

LEARNERS = ("sac_amp", "ppo_amp", "sac", "ppo")


def documented_differences() -> dict[str, dict[str, tuple[str, str]]]:
    """{learner: {key: (default, paper)}} from the table between the preset-differences markers."""
    text = (REPO / "docs" / "reproducing.md").read_text()
    block = re.search(r"<!-- preset-differences:.*?-->(.*?)<!-- /preset-differences -->", text, re.S)
    assert block, "docs/reproducing.md lost its preset-differences table"
    out: dict[str, dict[str, tuple[str, str]]] = {a: {} for a in LEARNERS}
    for line in block.group(1).splitlines():
        cells = [c.strip().strip("`") for c in line.strip().strip("|").split("|")]
        if len(cells) < 4 or cells[0] in ("learner", "") or set(cells[0]) <= {"-"}:
            continue
        out[cells[0]][cells[1]] = (cells[2], cells[3])
    return out


def _flat(node, prefix=""):
    out = {}
    for k, v in node.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _yaml_text(v) -> str:
    return {True: "true", False: "false"}.get(v, str(v)) if isinstance(v, bool) else str(v)


@pytest.mark.parametrize("terrain", ["flat", "wave"])
@pytest.mark.parametrize("algo", LEARNERS)
def test_presets_differ_exactly_by_the_documented_list(algo, terrain):
    base = [f"algo={algo}", f"terrain={terrain}", "scale=full"]
    default = _flat(OmegaConf.to_container(compose_run(base + ["preset=default"])))
    paper = _flat(OmegaConf.to_container(compose_run(base + ["preset=paper"])))
    diff = {
        k: (_yaml_text(default.get(k)), _yaml_text(paper.get(k)))
        for k in default.keys() | paper.keys()
        if default.get(k) != paper.get(k)
    }
    assert diff.pop("preset") == ("default", "paper")
    assert diff == documented_differences()[algo]


def test_no_preset_is_the_default_preset_and_the_command_line_wins():
    assert compose_run(["algo=ppo_amp"]) == compose_run(["algo=ppo_amp", "preset=default"])
    cfg = compose_run(["algo=ppo_amp", "preset=paper", "scale=cpu", "algo.amp.input_noise=1.5"])
    assert cfg.algo.amp.input_noise == 1.5 and cfg.algo.amp.loss == "escontrela"  # override wins, rest stays
    assert cfg.env.num_envs == 16  # scale=cpu's size kept


def test_unknown_preset_is_a_one_line_error():
    from ampbench.core.errors import UserError

    with pytest.raises(UserError, match="preset"):
        compose_run(["preset=nosuch"])
