"""Override parsing, seed ranges, sweep expansion and config composition (Hydra compose API)."""

from __future__ import annotations

import itertools
import re
from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from ampbench import schema
from ampbench.errors import UserError

CONFIG_DIR = Path(__file__).resolve().parent / "config"
_RANGE = re.compile(r"^(?P<key>[\w.]+)=(?P<a>[^=]*)\.\.(?P<b>[^=]*)$")


def expand_ranges(overrides: list[str]) -> list[str]:
    """Turn ``key=A..B`` (inclusive integer range) into Hydra's sweep syntax ``key=A,...,B``."""
    out = []
    for ov in overrides:
        m = _RANGE.match(ov)
        if not m:
            out.append(ov)
            continue
        key, a, b = m["key"], m["a"], m["b"]
        try:
            lo, hi = int(a), int(b)
        except ValueError:
            raise UserError(f"bad range {ov!r}: {key}=A..B needs integers A <= B") from None
        if lo > hi:
            raise UserError(f"bad range {ov!r}: start {lo} is greater than end {hi}")
        out.append(f"{key}=" + ",".join(str(i) for i in range(lo, hi + 1)))
    return out


def split_sweeps(overrides: list[str]) -> tuple[list[str], list[str], list[list[str]]]:
    """(fixed overrides, swept keys, one override list per job) from Hydra's override grammar."""
    try:
        parsed = OverridesParser.create().parse_overrides(overrides)
    except HydraException as e:
        raise UserError(f"bad override: {_one_line(e)}") from None
    fixed, swept_keys, choices = [], [], []
    for ov, text in zip(parsed, overrides):
        if ov.is_sweep_override():
            key = ov.get_key_element()
            swept_keys.append(key)
            choices.append([f"{key}={v}" for v in ov.sweep_string_iterator()])
        else:
            fixed.append(text)
    jobs = [fixed + list(combo) for combo in itertools.product(*choices)] if choices else [fixed]
    return fixed, swept_keys, jobs


def compose_run(overrides: list[str]) -> DictConfig:
    """Compose the run config for one job; bad groups, keys or types raise UserError."""
    from ampbench.plugins import load_plugins

    load_plugins()
    schema.register()
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base=None):
            cfg = compose(config_name="config", overrides=overrides)
        OmegaConf.resolve(cfg)
        OmegaConf.to_object(cfg)  # instantiates the dataclasses: type checks of every node
    except (HydraException, OmegaConfBaseException, ValueError) as e:
        raise UserError(f"bad config: {_one_line(e)}") from None
    finally:
        GlobalHydra.instance().clear()
    return cfg


def _one_line(e: BaseException) -> str:
    """Hydra and OmegaConf errors span several lines and chain causes; keep what names the problem."""
    lines: list[str] = []
    while e is not None:
        lines += [ln.strip() for ln in str(e).splitlines() if ln.strip()]
        e = e.__cause__
    skip = ("full_key:", "object_type", "reference_type")
    keep = list(dict.fromkeys(ln for ln in lines if not ln.startswith(skip)))
    full_key = next((ln.split(":", 1)[1].strip() for ln in lines if ln.startswith("full_key:")), "")
    msg = " ".join(keep[:6]) if keep else "invalid config"
    return f"{msg} (key: {full_key})" if full_key and full_key not in msg else msg
