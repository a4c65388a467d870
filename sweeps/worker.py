"""A sweep worker: runs trials of an existing study until its budget is spent.

Started by ``ampbench sweep`` as ``python -m ampbench.commands.cmd_sweep <sweep folder> --index i`` (the
command layer, which hands :func:`main` the platform's calls); it reads the sweep's
``sweep.yaml`` (written by the command after it created the study).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import sys
import time
import warnings
from pathlib import Path

import optuna
import yaml

from ampbench.core.errors import UserError
from ampbench.sweeps.config import SweepConfig
from ampbench.sweeps.space import Param, parse_space
from ampbench.sweeps.storage import StaleTrialHandler, open_storage, supports_heartbeat
from ampbench.sweeps.study import budget_state, grid_size, load_study
from ampbench.sweeps.trial import SweepPlatform, TrialRunner

SPEC_FILE = "sweep.yaml"
log = logging.getLogger("ampbench.sweeps")


def write_spec(folder: Path, cfg: SweepConfig, storage_url: str, trial_overrides: list[str]) -> Path:
    """Write what a worker needs (the resolved sweep config, storage URL, trial overrides)."""
    from ampbench.core.provenance import redact

    path = Path(folder) / SPEC_FILE
    sweep = dataclasses.asdict(cfg)
    if sweep.get("storage"):
        sweep["storage"] = redact(sweep["storage"])
    # the storage password stays out of the file: workers take the full URL from the environment
    spec = {
        "storage": redact(storage_url),
        "trial_overrides": [redact(o) for o in trial_overrides],
        "sweep": sweep,
    }
    tmp = path.with_suffix(".yaml.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(yaml.safe_dump(spec, sort_keys=False))
    tmp.replace(path)
    return path


STORAGE_ENV = "AMPBENCH_STORAGE_URL"  # the full URL (with its password), set by `ampbench sweep`
PASSWORD_ENV = "AMPBENCH_STORAGE_PASSWORD"  # or only the password, for workers started by hand


def storage_with_secret(url: str) -> str:
    """The redacted URL of sweep.yaml with its password back, from the environment."""
    from ampbench.core.provenance import REDACTED, redact

    full = os.environ.get(STORAGE_ENV, "")
    if full and redact(full) == url:
        return full
    if f":{REDACTED}@" in url:
        password = os.environ.get(PASSWORD_ENV)
        if not password:
            raise UserError(
                f"storage {url}: its password is not stored; set {PASSWORD_ENV} (or {STORAGE_ENV})"
            )
        return url.replace(f":{REDACTED}@", f":{password}@", 1)
    return url


def read_spec(folder: Path) -> tuple[SweepConfig, str, list[str]]:
    """Read a sweep folder's sweep.yaml back (config, storage URL, trial overrides)."""
    path = Path(folder) / SPEC_FILE
    if not path.is_file():
        raise UserError(f"{path} does not exist: not a sweep folder (run `ampbench sweep` first)")
    try:
        spec = yaml.safe_load(path.read_text())
        return SweepConfig(**spec["sweep"]), spec["storage"], list(spec["trial_overrides"])
    except (yaml.YAMLError, TypeError, KeyError, AttributeError) as exc:
        first = (str(exc).strip().splitlines() or [""])[0]
        raise UserError(
            f"corrupt {path}: {type(exc).__name__}: {first} (re-run `ampbench sweep` "
            "with the same settings to rewrite it)"
        ) from None


def open_sweep_storage(cfg: SweepConfig, url: str):
    """The study's storage with heartbeat + stale-trial retry where the storage supports it."""
    grace = cfg.grace_period or 2 * cfg.heartbeat_interval
    return open_storage(
        url,
        heartbeat_interval=cfg.heartbeat_interval or None,
        grace_period=grace,
        stale_callback=StaleTrialHandler(cfg.max_retry),
    )


def trial_budget(cfg: SweepConfig, space: list[Param]) -> int:
    """Trials the study should hold: n_trials, at most the grid's size for the grid sampler."""
    return min(cfg.n_trials, grid_size(space)) if cfg.sampler == "grid" else cfg.n_trials


def next_action(study: optuna.Study, budget: int, can_wait: bool) -> str:
    """'run' (a waiting trial or budget left), 'wait' (others still running) or 'stop'."""
    counted, waiting, running = budget_state(study)
    if waiting or counted < budget:
        return "run"
    # A running trial may belong to a killed worker: with heartbeats it goes stale and comes
    # back as a waiting retry, so stay until every running trial has ended.
    return "wait" if running and can_wait else "stop"


def run_worker(folder: Path, index: int, platform: SweepPlatform) -> int:
    """Run trials until the study's budget is spent; returns how many trials this worker ran."""
    cfg, url, overrides = read_spec(folder)
    space = parse_space(cfg.params)
    storage = open_sweep_storage(cfg, storage_with_secret(url))
    study = load_study(cfg, storage, space, index)
    runner = TrialRunner(cfg, space, overrides, Path(folder), compose=platform.compose, train=platform.train)
    budget, heartbeat = trial_budget(cfg, space), supports_heartbeat(storage)
    ran = 0
    while True:
        optuna.storages.fail_stale_trials(study)
        if not heartbeat:  # journal files: Optuna has no heartbeat there, the run locks tell
            requeue_dead_trials(study)
        action = next_action(study, budget, heartbeat)
        if action == "stop":
            return ran
        if action == "wait":
            time.sleep(min(5, max(1, cfg.heartbeat_interval)))
            continue
        run_one_trial(study, runner)
        ran += 1


def run_one_trial(study: optuna.Study, runner) -> None:
    """One trial, as study.optimize(n_trials=1, catch=Exception) runs it, except for an interrupt.

    A crashed trial is recorded FAIL (with its error) and the study goes on. A trial stopped by
    SIGTERM / SIGINT (its runs checkpointed, status `interrupted`) is put back to WAITING, not
    FAIL: the next worker, or the rerun sweep, takes it again with the same parameters and the
    runs resume from their checkpoints. Optuna's optimize() records any KeyboardInterrupt as FAIL.
    """
    from optuna.storages._heartbeat import get_heartbeat_thread  # what optimize() uses
    from optuna.trial import TrialState

    trial = study.ask()
    with get_heartbeat_thread(trial._trial_id, study._storage):
        try:
            value = runner(trial)
        except optuna.TrialPruned as exc:
            study.tell(trial, state=TrialState.PRUNED)
            print_trial(trial, "PRUNED", None, str(exc))
        except KeyboardInterrupt:
            study._storage.set_trial_state_values(trial._trial_id, TrialState.WAITING)
            log.warning("trial %d interrupted: back to WAITING, resumed on the next run", trial.number)
            raise
        except Exception as exc:  # noqa: BLE001 - recorded on the trial, the study goes on
            study.tell(trial, state=TrialState.FAIL)
            log.warning("trial %d failed: %s", trial.number, f"{type(exc).__name__}: {exc}"[:500])
            print_trial(trial, "FAIL", None, f"{type(exc).__name__}: {exc}"[:200])
        else:
            study.tell(trial, value)
            print_trial(trial, "COMPLETE", value)


def print_trial(trial, state: str, value: float | None, why: str = "") -> None:
    """One console line per finished trial: number, state, value, parameters (and why, if not COMPLETE)."""
    params = " ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in trial.params.items())
    shown = "-" if value is None else f"{value:.4g}"
    print(f"trial {trial.number}: {state} value={shown} {params}" + (f" ({why})" if why else ""), flush=True)


def trial_is_dead(trial, stale_s: float = 600.0) -> bool:
    """A RUNNING trial whose worker is gone: its pid dead on this host, or (another host) every
    run folder's lock stale by its heartbeat (``ampbench.core.runlock``)."""
    import socket

    from ampbench.core.runlock import owner, pid_alive

    host, _, pid = str(trial.user_attrs.get("worker", "")).rpartition(":")
    if host == socket.gethostname() and pid.isdigit():
        return not pid_alive(int(pid))
    dirs = trial.user_attrs.get("run_dirs", [])
    locks = [owner(d) for d in dirs]
    return bool(dirs) and all(lk is not None and lk.stale_reason(stale_s) for lk in locks)


def requeue_dead_trials(study: optuna.Study, stale_s: float = 600.0) -> list[int]:
    """Put RUNNING trials of dead workers back to WAITING: the next worker resumes their runs."""
    from optuna.trial import TrialState

    back = []
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        if trial_is_dead(t, stale_s):
            study._storage.set_trial_state_values(t._trial_id, TrialState.WAITING)
            log.warning(
                "trial %d: its worker %s is gone; back to WAITING", t.number, t.user_attrs.get("worker")
            )
            back.append(t.number)
    return back


def quiet_optuna() -> None:
    """Keep Optuna's per-trial log lines, drop its experimental-feature warnings."""
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    warnings.filterwarnings("ignore", category=FutureWarning, module="optuna")
    # run_one_trial runs ask/tell under optimize()'s own heartbeat thread
    warnings.filterwarnings(
        "ignore", message="Heartbeat of storage is supposed to be used with Study.optimize"
    )


def main(argv, platform: SweepPlatform) -> int:
    """Entry point of a worker process (``argv``: ``<sweep folder> [--index i]``)."""
    parser = argparse.ArgumentParser(prog="python -m ampbench.commands.cmd_sweep")
    parser.add_argument("folder", type=Path)
    parser.add_argument("--index", type=int, default=0)
    args = parser.parse_args(argv)
    quiet_optuna()
    try:
        ran = run_worker(args.folder, args.index, platform)
    except UserError as exc:
        print(f"ampbench: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"worker {args.index}: interrupted", file=sys.stderr)
        return 130
    print(f"worker {args.index}: ran {ran} trial(s)", file=sys.stderr)
    return 0
