"""One Optuna trial as real training runs: compose, train, reduce the metrics table."""

from __future__ import annotations

import json
import math
import os
import socket
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional

import optuna
from omegaconf import OmegaConf

from ampbench.core.errors import RunPruned, UserError
from ampbench.sweeps.config import SweepConfig
from ampbench.sweeps.objective import PruningCallback, normalise, read_metrics, reduce_metric
from ampbench.sweeps.space import Param, to_overrides
from ampbench.sweeps.storage import update_meta


@dataclass(frozen=True)
class SweepPlatform:
    """What a sweep takes from the platform above it, handed down by the command that starts it
    (``ampbench.commands.cmd_sweep.sweep_platform``): sweeps import only ampbench's core, so composing and
    training a run, and the GPUs of the machine, come in as calls (tests pass stand-ins)."""

    compose: Callable[[list[str]], Any]  # run overrides -> the composed run config
    # train(cfg, run_dir, callbacks=(), quiet=False, overrides=None): one run into run_dir
    train: Callable[..., Any]
    # worker index -> the index of its GPU when the machine has several, else None
    worker_gpu: Callable[[int], Optional[int]] = lambda index: None
    # a worker process's command line before ``<sweep folder> --index i``
    worker_command: tuple[str, ...] = ()


_MISSING = "__ampbench_missing__"


def select(cfg, key: str) -> Any:
    """The plain value of a key of a composed config; UserError when it does not exist."""
    value = OmegaConf.select(cfg, key, default=_MISSING)
    if isinstance(value, str) and value == _MISSING:
        raise UserError(f"sweep.params: {key!r} is not a key of the trial config")
    return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value


def lookup(compose: Callable, overrides: list[str], key: str) -> Any:
    """The value of a config key after composing the given overrides."""
    return select(compose(list(overrides)), key)


def validate_space(space: list[Param], overrides: list[str], compose: Callable):
    """Compose the trial config at each range's ends (bad key/value -> UserError); returns the base config."""
    base = _compose_checked(compose, overrides, "the trial overrides")
    for p in space:
        for key in filter(None, (p.key, p.times)):
            select(base, key)
    for end in (0, 1):
        values = {p.name: p.extremes()[end] for p in space}
        param_over = to_overrides(space, values, lambda key: select(base, key))
        _compose_checked(compose, list(overrides) + param_over, " ".join(param_over))
    return base


def _compose_checked(compose: Callable, overrides: list[str], what: str):
    """Compose, turning any composition failure into a one-line UserError."""
    try:
        return compose(list(overrides))
    except UserError as exc:
        raise UserError(f"sweep: {what}: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - Hydra raises several types for bad overrides
        first = (str(exc).strip().splitlines() or [""])[0]
        raise UserError(f"sweep: {what}: {type(exc).__name__}: {first}") from None


def _resumable(run_dir: Path) -> bool:
    """A run folder left by an interrupted (or killed) trial of the same number."""
    meta = run_dir / "meta.json"
    if not meta.is_file():
        return False
    try:
        return json.loads(meta.read_text()).get("status") in ("interrupted", "running")
    except ValueError:
        return False


class TrialRunner:
    """Optuna objective: draw the parameters, train seeds_per_trial runs, return the mean normalised score."""

    def __init__(
        self,
        cfg: SweepConfig,
        space: list[Param],
        overrides: list[str],
        folder: Path,
        compose: Callable,
        train: Callable,
    ):
        self.cfg, self.space, self.overrides, self.folder = cfg, space, list(overrides), Path(folder)
        self.compose, self.train = compose, train

    def __call__(self, trial: optuna.Trial) -> float:
        """Run the trial; a crash is recorded on the trial before Optuna marks it FAIL."""
        try:
            return self._run(trial)
        except optuna.TrialPruned:
            raise
        except Exception as exc:
            trial.set_user_attr("error", f"{type(exc).__name__}: {exc}"[:2000])
            raise

    def _run(self, trial: optuna.Trial) -> float:
        """Body of a trial (see __call__)."""
        values = {p.name: p.suggest(trial) for p in self.space}
        param_over = to_overrides(self.space, values, lambda key: lookup(self.compose, self.overrides, key))
        over = self.overrides + param_over
        seeds = self._seeds(over)
        run_dirs = [self.folder / self._run_name(trial.number, k) for k in range(len(seeds))]
        trial.set_user_attr("overrides", param_over)
        trial.set_user_attr("run_dirs", [str(d) for d in run_dirs])
        trial.set_user_attr("worker", f"{socket.gethostname()}:{os.getpid()}")
        trial.set_user_attr("worker_pid", os.getpid())
        scores, raws = [], []
        for k, (seed_over, run_dir) in enumerate(zip(seeds, run_dirs)):
            raw = self._train_one(trial, over + seed_over, run_dir, report=(k == 0))
            raws.append(raw)
            scores.append(normalise(raw, self.cfg.objective_bounds))
            trial.set_user_attr("raw", raws)
        score = sum(scores) / len(scores)
        if not math.isfinite(score):
            raise ValueError(f"objective is not finite ({score}) for raw values {raws}")
        return score

    def _seeds(self, over: list[str]) -> list[list[str]]:
        """Seed overrides of the trial's runs: none for one seed, seed=base+k otherwise."""
        if self.cfg.seeds_per_trial == 1:
            return [[]]
        base = int(lookup(self.compose, over, "seed"))
        return [[f"seed={base + k}"] for k in range(self.cfg.seeds_per_trial)]

    def _time_limit(self) -> list:
        """sweep.trial_timeout_s: a callback that prunes a run past its time (none when unset)."""
        from ampbench.sweeps.objective import TimeLimitCallback

        return [TimeLimitCallback(self.cfg.trial_timeout_s)] if self.cfg.trial_timeout_s else []

    def _run_name(self, number: int, k: int) -> str:
        """trial_<n> or trial_<n>_seed<k>."""
        return f"trial_{number}" if self.cfg.seeds_per_trial == 1 else f"trial_{number}_seed{k}"

    def _train_one(self, trial: optuna.Trial, over: list[str], run_dir: Path, report: bool) -> float:
        """One training run of the trial; returns its raw (not normalised) objective."""
        c = self.cfg
        # experiment/run_name/tags make the run folder's config and meta.json name the trial.
        over = over + [
            f"experiment=sweeps/{c.name}",
            f"run_name={run_dir.name}",
            f"++tags.sweep={c.name}",
            f"++tags.trial={trial.number}",
        ]
        tag = {"study": c.name, "trial": trial.number, "params": trial.params, "overrides": over}
        if _resumable(run_dir):  # an interrupted trial taken again: continue its run
            over = over + ["resume=true"]
        run_cfg = self.compose(list(over))
        run_dir.mkdir(parents=True, exist_ok=True)
        # Tagged before training so a killed worker's folder still says which trial it was.
        (run_dir / "trial.json").write_text(json.dumps(tag, indent=2, default=str))
        # Only the first seed reports intermediate values: Optuna keeps one value per step.
        callback = PruningCallback(
            trial,
            c.objective_metric,
            c.objective_reduce,
            c.objective_fraction,
            c.objective_bounds,
            report=report,
        )
        try:
            # The trainer re-raises RunPruned after closing the run with status "pruned".
            self.train(
                run_cfg, run_dir, callbacks=[callback, *self._time_limit()], quiet=True, overrides=over
            )
        except RunPruned as exc:
            raise optuna.TrialPruned(str(exc)) from None
        finally:
            update_meta(run_dir, {"sweep": tag})
        return reduce_metric(
            read_metrics(run_dir), c.objective_metric, c.objective_reduce, c.objective_fraction
        )
