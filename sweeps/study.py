"""Optuna study of a sweep: sampler, pruner, creation, and the trial budget."""

from __future__ import annotations

import importlib.util
import math

import optuna
from optuna.trial import TrialState

from ampbench.core.errors import UserError
from ampbench.sweeps.config import SweepConfig
from ampbench.sweeps.space import Param

SAMPLERS = ("tpe", "random", "grid", "cmaes")
PRUNERS = ("median", "hyperband", "none")


def check_settings(cfg: SweepConfig, space: list[Param]) -> None:
    """Reject sampler, pruner and direction settings that cannot work, before any storage is touched."""
    if cfg.direction not in ("maximize", "minimize"):
        raise UserError(f"sweep.direction must be maximize or minimize, got {cfg.direction!r}")
    if cfg.sampler not in SAMPLERS:
        raise UserError(f"sweep.sampler must be one of {', '.join(SAMPLERS)}, got {cfg.sampler!r}")
    if cfg.pruner not in PRUNERS:
        raise UserError(f"sweep.pruner must be one of {', '.join(PRUNERS)}, got {cfg.pruner!r}")
    if cfg.n_trials < 0 or cfg.seeds_per_trial < 1:
        raise UserError("sweep.n_trials must be >= 0 and sweep.seeds_per_trial >= 1")
    if cfg.sampler == "cmaes":
        if importlib.util.find_spec("cmaes") is None:
            raise UserError("sweep.sampler=cmaes needs the 'cmaes' package, which is not installed")
        if all(p.kind == "categorical" for p in space):
            raise UserError("sweep.sampler=cmaes needs at least one float or int parameter")
    if cfg.sampler == "grid":
        for p in space:
            p.grid()  # raises for a float range without a step


def grid_size(space: list[Param]) -> int:
    """How many points the grid sampler visits."""
    return math.prod(len(p.grid()) for p in space)


def make_sampler(cfg: SweepConfig, space: list[Param], worker: int = 0) -> optuna.samplers.BaseSampler:
    """The configured sampler; each worker gets seed + index so parallel workers don't repeat each other."""
    seed = int(cfg.sampler_seed) + int(worker)
    if cfg.sampler == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    if cfg.sampler == "grid":
        return optuna.samplers.GridSampler({p.name: p.grid() for p in space}, seed=seed)
    if cfg.sampler == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=seed, n_startup_trials=cfg.n_startup_trials)
    # constant_liar: running trials of other workers count as bad points, so TPE spreads them.
    return optuna.samplers.TPESampler(seed=seed, n_startup_trials=cfg.n_startup_trials, constant_liar=True)


def make_pruner(cfg: SweepConfig) -> optuna.pruners.BasePruner:
    """The configured pruner (median, Hyperband or none)."""
    if cfg.pruner == "median":
        return optuna.pruners.MedianPruner(
            n_startup_trials=cfg.n_startup_trials, n_warmup_steps=cfg.pruner_warmup_steps
        )
    if cfg.pruner == "hyperband":
        return optuna.pruners.HyperbandPruner(
            min_resource=cfg.hyperband_min_resource, reduction_factor=cfg.hyperband_reduction_factor
        )
    return optuna.pruners.NopPruner()


def create_study(cfg: SweepConfig, storage, space: list[Param]) -> optuna.Study:
    """Create the study, or load it when it exists (re-running a sweep continues it)."""
    try:
        study = optuna.create_study(
            storage=storage,
            study_name=cfg.name,
            direction=cfg.direction,
            sampler=make_sampler(cfg, space),
            pruner=make_pruner(cfg),
            load_if_exists=True,
        )
    except Exception as exc:  # noqa: BLE001 - a storage that refuses the study is the user's problem
        raise UserError(f"cannot create or load study {cfg.name!r}: {type(exc).__name__}: {exc}") from None
    if study.direction.name.lower() != cfg.direction:
        raise UserError(
            f"study {cfg.name!r} exists with direction {study.direction.name.lower()}, "
            f"the config says {cfg.direction}"
        )
    study.set_user_attr("objective", describe_objective(cfg))
    _name_objective(study, cfg)
    return study


def load_study(cfg: SweepConfig, storage, space: list[Param], worker: int) -> optuna.Study:
    """Load an existing study in a worker, with that worker's sampler."""
    return optuna.load_study(
        study_name=cfg.name,
        storage=storage,
        sampler=make_sampler(cfg, space, worker),
        pruner=make_pruner(cfg),
    )


def describe_objective(cfg: SweepConfig) -> str:
    """The objective in words, e.g. 'task_reward last_fraction(0.2) normalised to [0, 100]'."""
    how = (
        f"last_fraction({cfg.objective_fraction})"
        if cfg.objective_reduce == "last_fraction"
        else cfg.objective_reduce
    )
    low, high = cfg.objective_bounds
    return f"{cfg.objective_metric} {how} normalised to [{low}, {high}]"


def _name_objective(study: optuna.Study, cfg: SweepConfig) -> None:
    """Give the objective a readable name (optuna-dashboard shows study metric names)."""
    study.set_metric_names([describe_objective(cfg)])


def retried_numbers(trials) -> set[int]:
    """Numbers of stale trials that Optuna re-queued (their clone carries the budget instead)."""
    cb = optuna.storages.RetryHeartbeatStaleTrialCallback
    # retry_history covers chains (a retried trial that went stale again and was re-queued).
    return {n for t in trials for n in cb.retry_history(t)}


def budget_state(study: optuna.Study) -> tuple[int, int, int]:
    """(counted, waiting, running) trials; a worker starts a new trial while counted < n_trials."""
    trials = study.get_trials(deepcopy=False)
    retried = retried_numbers(trials)
    counted = sum(1 for t in trials if t.number not in retried)
    waiting = sum(1 for t in trials if t.state == TrialState.WAITING)
    running = sum(1 for t in trials if t.state == TrialState.RUNNING)
    return counted, waiting, running
