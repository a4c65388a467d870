"""``ampbench sweep``: validate, create the study, run the workers, write the sensitivity outputs."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

from ampbench.core.errors import UserError
from ampbench.core.threads import share_cores
from ampbench.sweeps.compose import compose_sweep, split_tokens
from ampbench.sweeps.config import SweepConfig
from ampbench.sweeps.objective import check_objective
from ampbench.sweeps.sensitivity import check_importance, write_sensitivity
from ampbench.sweeps.space import parse_space
from ampbench.sweeps.storage import resolve_url
from ampbench.sweeps.study import check_settings, create_study
from ampbench.sweeps.trial import SweepPlatform, validate_space
from ampbench.sweeps.worker import STORAGE_ENV, open_sweep_storage, quiet_optuna, run_worker, write_spec


def sweep_folder(cfg: SweepConfig, runs_dir: str) -> Path:
    """<runs_dir>/sweeps/<study> unless the sweep config names a folder."""
    return Path(cfg.folder) if cfg.folder else Path(runs_dir) / "sweeps" / cfg.name


def with_scale(overrides: list[str]) -> list[str]:
    """The rule of `ampbench run`: without CUDA and without an explicit scale=, the small CPU settings."""
    import torch

    if any(o.startswith("scale=") for o in overrides) or torch.cuda.is_available():
        return overrides
    return overrides + ["scale=cpu"]


def params_for_scale(cfg, overrides: list[str]) -> dict:
    """The search space at the trials' scale: at scale=cpu, sweep.cpu_params' specs replace params' own."""
    scale = next((o.split("=", 1)[1] for o in reversed(overrides) if o.startswith("scale=")), None)
    if scale != "cpu" or not cfg.cpu_params:
        return cfg.params

    def merge(base: dict, over: dict) -> dict:
        out = dict(base)
        for k, v in over.items():
            # a spec (has type:) replaces; a nested group (algo: {...}) merges key by key
            is_group = isinstance(v, dict) and "type" not in v and isinstance(out.get(k), dict)
            out[k] = merge(out[k], v) if is_group else v
        return out

    return merge(dict(cfg.params), dict(cfg.cpu_params))


def prepare(tokens: list[str], platform: SweepPlatform):
    """Check every input, then create (or load) the study; nothing is written before the checks pass."""
    req = split_tokens(tokens)
    cfg = compose_sweep(req)
    overrides = with_scale(list(cfg.overrides) + req.trial_overrides)
    cfg.params = params_for_scale(cfg, overrides)
    space = parse_space(cfg.params)
    check_objective(cfg.objective_reduce, cfg.objective_fraction, cfg.objective_bounds)
    check_settings(cfg, space)
    check_importance(cfg.importance)
    if cfg.heartbeat_interval < 0 or cfg.max_retry < 0:
        raise UserError("sweep.heartbeat_interval and sweep.max_retry must be >= 0")
    if cfg.trial_timeout_s is not None and cfg.trial_timeout_s <= 0:
        raise UserError(f"sweep.trial_timeout_s={cfg.trial_timeout_s:g}: must be > 0 (or null: no limit)")
    base = validate_space(space, overrides, platform.compose)
    folder = sweep_folder(cfg, base.runs_dir)
    url = resolve_url(cfg.storage, folder)
    if cfg.storage in (None, ""):
        folder.mkdir(parents=True, exist_ok=True)  # the default SQLite file lives in it
    storage = open_sweep_storage(cfg, url)
    # Created here, before any worker starts: workers only load it (two processes creating a
    # fresh SQLite database at once crash).
    study = create_study(cfg, storage, space)
    folder.mkdir(parents=True, exist_ok=True)
    write_spec(folder, cfg, url, overrides)
    os.environ[STORAGE_ENV] = url  # the workers' (and this process's) way to the password
    return cfg, folder, study


def worker_env(index: int, platform: SweepPlatform, workers: int = 1) -> dict:
    """Environment of worker ``index`` of ``workers``: its own GPU (the launcher's round robin) when
    there are several, else its share of the CPU's cores for torch (core.threads)."""
    env = dict(os.environ)
    k = platform.worker_gpu(index)
    if k is None:
        return share_cores(env, workers)
    ids = [d.strip() for d in env.get("CUDA_VISIBLE_DEVICES", "").split(",") if d.strip()]
    # The worker sees only its GPU (as cuda:0), so trials' device=auto lands on it.
    env["CUDA_VISIBLE_DEVICES"] = ids[k] if k < len(ids) else str(k)
    return env


def launch_workers(folder: Path, n: int, platform: SweepPlatform, study=None) -> list[int]:
    """Start n worker processes on this machine, wait for them, return their exit codes."""
    if not platform.worker_command:
        raise ValueError("launch_workers: the platform gave no worker command")
    logs = folder / "logs"
    logs.mkdir(exist_ok=True)
    procs = []
    for i in range(n):
        out = open(logs / f"worker_{i}.log", "ab")
        cmd = [*platform.worker_command, str(folder), "--index", str(i)]
        # own session: a terminal's Ctrl-C reaches the parent only, which forwards it once
        # (a worker signalled twice would stop at once, without its checkpoint)
        procs.append(
            (
                subprocess.Popen(
                    cmd,
                    stdout=out,
                    stderr=subprocess.STDOUT,
                    env=worker_env(i, platform, n),
                    start_new_session=True,
                ),
                out,
            )
        )
    print(f"sweep: {n} workers started (logs in {logs})", file=sys.stderr)
    with _forward_signals([p for p, _ in procs]):
        seen: set[int] = set()
        while any(proc.poll() is None for proc, _ in procs):
            _print_finished(study, seen)  # the workers' own lines go to their logs
            time.sleep(2)
        _print_finished(study, seen)
        codes = []
        for proc, out in procs:
            codes.append(proc.wait())
            out.close()
    return codes


def _print_finished(study, seen: set[int]) -> None:
    """A line per trial finished since the last call (as a single worker prints them)."""
    from ampbench.sweeps.worker import print_trial

    if study is None:
        return
    for t in study.get_trials(deepcopy=False):
        if t.state.is_finished() and t.number not in seen:
            seen.add(t.number)
            print_trial(t, t.state.name, t.value)


@contextlib.contextmanager
def _forward_signals(procs):
    """SIGTERM / SIGINT to the sweep are passed on to its workers, which checkpoint and stop; the
    parent keeps waiting for them (their trials go back to WAITING, resumed by a rerun)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def forward(signum, frame):
        print(
            f"sweep: {signal.Signals(signum).name}: stopping the workers (their runs checkpoint)",
            file=sys.stderr,
        )
        for p in procs:
            if p.poll() is None:
                p.send_signal(signum)

    previous = {s: signal.signal(s, forward) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def summary(study) -> str:
    """One line per trial state, and the best trial."""
    counts = Counter(t.state.name for t in study.get_trials(deepcopy=False))
    line = ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) or "no trials"
    try:
        best = study.best_trial
        line += f"; best trial {best.number}: {best.value:.4g} {best.params}"
    except ValueError:
        pass
    return f"study {study.study_name}: {line}"


def run_sweep(tokens: list[str], platform: SweepPlatform) -> int:
    """The whole command; returns the exit status (1 when a worker process died)."""
    quiet_optuna()
    cfg, folder, study = prepare(tokens, platform)
    print(f"sweep: study {cfg.name!r} in {folder} ({study.user_attrs.get('objective')})", file=sys.stderr)
    status = 0
    if cfg.workers == 1:
        run_worker(folder, 0, platform)
    else:
        codes = launch_workers(folder, cfg.workers, platform, study)
        dead = [f"worker {i} (exit {c})" for i, c in enumerate(codes) if c != 0]
        if dead:
            print(
                f"sweep: {', '.join(dead)} stopped abnormally; re-run the command to continue the study",
                file=sys.stderr,
            )
            status = 1
    outputs = write_sensitivity(study, folder, cfg)
    print(summary(study))
    print(f"sensitivity: {outputs['md']}")
    return status
