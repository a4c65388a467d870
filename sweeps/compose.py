"""Command-line tokens of ``ampbench sweep`` -> a typed SweepConfig plus the trials' overrides."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from ampbench.core.errors import UserError
from ampbench.sweeps.config import SweepConfig


def config_dir() -> Path:
    """The Hydra config tree of ampbench (platform/config)."""
    from ampbench.core.paths import CONFIG_DIR

    return CONFIG_DIR


@dataclass
class SweepRequest:
    """What ``ampbench sweep`` was asked: the sweep option, its overrides, the trials' overrides."""

    sweep: Optional[str] = None
    sweep_overrides: list[str] = field(default_factory=list)
    trial_overrides: list[str] = field(default_factory=list)
    workers: Optional[int] = None
    storage: Optional[str] = None


def split_tokens(tokens: list[str]) -> SweepRequest:
    """Sort the tokens: sweep=, sweep.*=, workers=, storage= are the sweep's; the rest go to every trial."""
    req = SweepRequest()
    for tok in tokens:
        key, eq, value = tok.partition("=")
        if not eq and not tok.startswith("~"):  # ~key (Hydra's deletion) needs no value
            raise UserError(f"expected key=value, got {tok!r}")
        if key == "sweep":
            req.sweep = value
        elif key.startswith("sweep.") or key.startswith("+sweep.") or key.startswith("~sweep."):
            req.sweep_overrides.append(tok)
        elif key == "workers":
            try:
                req.workers = int(value)
            except ValueError:
                raise UserError(f"workers must be an integer, got {value!r}") from None
            if req.workers < 1:
                raise UserError(f"workers must be >= 1, got {req.workers}")
        elif key == "storage":
            # Kept out of Hydra: a URL's ':' '/' '?' characters need no quoting this way.
            req.storage = value
        else:
            req.trial_overrides.append(tok)
    return req


def available_sweeps() -> list[str]:
    """Names of the sweep configs in platform/config/sweep."""
    return sorted(p.stem for p in (config_dir() / "sweep").glob("*.yaml"))


def _register_schema() -> None:
    """Put ``sweep/sweep_schema`` in Hydra's ConfigStore: the sweep's yaml options start from it.

    Registered here rather than by ``ampbench.composition.schema``: the sweep group is composed by this
    module alone, and a run's schema does not depend on the sweeps that run it.
    """
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(group="sweep", name="sweep_schema", node=SweepConfig)


def compose_sweep(req: SweepRequest) -> SweepConfig:
    """Compose the sweep config from its yaml option and overrides, typed by SweepConfig."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf

    names = available_sweeps()
    if not req.sweep:
        raise UserError(f"name a sweep config: sweep=<name> (available: {', '.join(names) or 'none'})")
    if req.sweep not in names:
        raise UserError(f"unknown sweep config {req.sweep!r} (available: {', '.join(names) or 'none'})")
    _register_schema()
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(config_dir()), version_base=None):
            node = compose(overrides=[f"+sweep={req.sweep}", *req.sweep_overrides]).sweep
            cfg: SweepConfig = OmegaConf.to_object(node)
    except Exception as exc:  # noqa: BLE001 - Hydra/OmegaConf errors name the bad key: keep one line
        first = (str(exc).strip().splitlines() or [""])[0]
        raise UserError(f"sweep config {req.sweep}: {first}") from None
    finally:
        GlobalHydra.instance().clear()
    if not isinstance(cfg, SweepConfig):
        raise UserError(
            f"sweep config {req.sweep} does not start from sweep_schema (defaults: [sweep_schema, _self_])"
        )
    cfg.name = cfg.name or req.sweep
    if req.workers is not None:
        cfg.workers = req.workers
    if req.storage is not None:
        cfg.storage = req.storage
    return cfg
