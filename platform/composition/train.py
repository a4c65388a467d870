"""The training driver: runs a learner inside a run folder, logging, checkpointing, evaluating.

A run's state never lies: the folder is locked by its writer (``ampbench.core.runlock``), signals
stop it between iterations (``ampbench.core.stop``), every way it ends after the folder exists is
recorded in meta.json (completed, interrupted, pruned, diverged, failed with a one-line reason),
and no checkpoint with NaN or inf values replaces a finite one.
"""

from __future__ import annotations

import math
import os
import socket
import time
import traceback
from pathlib import Path
from typing import Any, Iterable, Protocol

import torch
from omegaconf import DictConfig, OmegaConf

from ampbench.core import provenance
from ampbench.composition.builders import build_env, build_run, resolve_device
from ampbench.composition.compose import override_files
from ampbench.envs.errors import NonFiniteActionError
from ampbench.core.errors import RunFailed, RunPruned, TrainingDiverged, UserError
from ampbench.core.progress import TrainProgress
from ampbench.core.runlock import LockLost, RunLock
from ampbench.core.runlog import run_log
from ampbench.core.runstore import (
    RunStore,
    atomic_write_text,
    check_resume_overrides,
    iso_time,
    load_learner_state,
    one_line,
    remove_temp_files,
)
from ampbench.core.stop import StopSignals
from ampbench.composition.warmstart import warm_start
from ampbench.composition.divergence import non_finite_entry, non_finite_losses


class Callback(Protocol):
    def on_log(self, step: int, row: dict[str, float]) -> None: ...


def train_run(
    cfg: DictConfig,
    run_dir: Path,
    callbacks: Iterable[Callback] = (),
    quiet: bool = False,
    overrides: list[str] | None = None,
) -> dict[str, float]:
    """Train one run into ``run_dir`` (resuming it when ``cfg.resume``); returns the last row.

    ``overrides`` (the job's Hydra overrides) are kept in meta.json, so that `ampbench resume`
    and `ampbench eval` compose exactly the same typed config again, with the per-combination
    override files they applied (``override_files``). Raises RunLocked (another
    live writer), UserError (bad input, recorded as `failed` once the folder exists), RunFailed
    (any other failure, recorded), RunInterrupted, RunPruned or TrainingDiverged (recorded).
    """
    run_dir = Path(run_dir)
    device = resolve_device(cfg)
    lock = RunLock(run_dir, stale_s=cfg.run.lock_stale_s).acquire()
    stop = StopSignals(lock)
    try:
        with stop:
            store, state = _open_store(cfg, run_dir, device, overrides)
            stop.store = store
            with run_log(run_dir) as log:
                log.info("%s %s (pid %d)", "resume" if cfg.resume else "start", run_dir, os.getpid())
                try:
                    row = _train(cfg, store, state, list(callbacks), quiet, stop, lock)
                    log.info("completed")
                    return row
                except BaseException as e:
                    _record_end(store, e)
                    log.info(
                        "%s: %s", store.meta().get("status"), store.meta().get("error", type(e).__name__)
                    )
                    if isinstance(e, Exception) and not isinstance(
                        e, (UserError, RunFailed, RunPruned, TrainingDiverged, LockLost)
                    ):
                        raise RunFailed(one_line(e), run_dir) from e
                    raise
    finally:
        lock.release()


def _backend_used(cfg: DictConfig) -> str:
    """The simulator a run steps: backend=auto resolved (mujoco / mjwarp), ``gym`` for gym envs."""
    from ampbench.composition.builders import resolve_backend

    return "gym" if cfg.env.name == "gym" else resolve_backend(cfg)


def _open_store(cfg: DictConfig, run_dir: Path, device, overrides) -> tuple[RunStore, dict | None]:
    """Create the run folder, or reopen it for a resume (under the lock: nobody else writes it)."""
    store = RunStore(run_dir)
    if not cfg.resume:
        meta = provenance.collect(str(device))
        # the per-combination files its overrides applied (without overrides: not known here)
        files = {"override_files": override_files(list(overrides))} if overrides is not None else {}
        store = RunStore.create(
            run_dir,
            cfg,
            {
                **meta,
                **files,
                "overrides": list(overrides or []),
                "experiment": cfg.experiment,
                "seed": cfg.seed,
                "tags": dict(cfg.tags),
                "backend": _backend_used(cfg),
            },
        )
        return store, None
    if not store.exists():
        raise UserError(f"cannot resume {run_dir}: no run there")
    changes = check_resume_overrides(store, overrides, cfg.run.allow_changes)
    remove_temp_files(run_dir)  # left by a write that a kill cut short
    try:
        state = store.load_checkpoint() if store.checkpoint_path.exists() else None
    except UserError as e:
        store.set_status("failed", error=str(e))
        raise
    if state is None:
        print(
            f"ampbench: {run_dir} has no checkpoint (stopped before its first one): starting it over",
            flush=True,
        )
    meta = {
        k: v for k, v in store.meta().items() if k not in ("error", "traceback", "end_time", "end_time_iso")
    }
    now = time.time()
    if changes:  # accepted with run.allow_changes=true: the run's record says what changed, when
        meta["override_history"] = meta.get("override_history", []) + [
            {
                "time": now,
                "time_iso": iso_time(now),
                "previous": meta.get("overrides", []),
                "changes": changes,
            }
        ]
        meta["overrides"] = list(overrides or [])
        meta["override_files"] = override_files(list(overrides or []))  # those the new overrides apply
        atomic_write_text(run_dir / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
        print(f"ampbench: {run_dir}: resuming with changed overrides: {'; '.join(changes)}", flush=True)
    store.write_meta(
        {
            **meta,
            "resumed_at": now,
            "resumed_at_iso": iso_time(now),
            "command": provenance.command(),
            "pid": os.getpid(),
            "host": socket.gethostname(),
        }
    )
    return store, state


def _train(
    cfg, store: RunStore, state, callbacks, quiet, stop: StopSignals, lock: RunLock
) -> dict[str, float]:
    objs = build_run(cfg)
    stop.check("during the build: no checkpoint (resume starts the run over)")
    lock.refresh(force=True)
    trainer = _Trainer(cfg, store, objs, callbacks, quiet, stop, lock)
    return trainer.run(state)


def _record_end(store: RunStore, e: BaseException) -> None:
    """The status an exception ends a run with (LockLost: none, the folder is someone else's now)."""
    if isinstance(e, LockLost):
        return
    if isinstance(e, RunPruned):
        store.set_status("pruned")
    elif isinstance(e, TrainingDiverged):
        store.set_status("diverged", error=str(e))
    elif isinstance(e, KeyboardInterrupt):
        store.set_status("interrupted", error=str(e) or "interrupted")
    elif isinstance(e, UserError):
        store.set_status("failed", error=str(e))
    else:
        store.set_status("failed", error=one_line(e), traceback=traceback.format_exc(limit=12))


class _Trainer:
    def __init__(
        self,
        cfg: DictConfig,
        store: RunStore,
        objs,
        callbacks: list,
        quiet: bool,
        stop: StopSignals,
        lock: RunLock,
    ) -> None:
        self.cfg, self.store, self.objs, self.callbacks = cfg, store, objs, callbacks
        self.stop, self.lock = stop, lock
        self.learner = objs.learner
        self.n = self.learner.num_envs
        self.total_steps = max(1, math.ceil(cfg.total_env_steps / self.n))  # vectorised steps
        self.writer = store.metrics_writer()
        self.wall_offset = 0.0
        self.episodes = 0  # finished training episodes, cumulative
        self.progress = TrainProgress(self.total_steps, self.n, enabled=cfg.log.progress and not quiet)
        self.tb = _tensorboard(store.path) if cfg.log.tensorboard else None
        self.eval_env = None

    def run(self, state: dict[str, Any] | None) -> dict[str, float]:
        if state is not None:
            self._restore(state)
        elif self.cfg.resume:  # killed before its first checkpoint: start over, rows included
            self.writer.truncate_after(0)
        elif self.cfg.init_from:
            src = warm_start(
                self.learner, self.cfg.init_from, self.cfg.seed, self.cfg.init_parts, self.cfg.runs_dir
            )
            self.store.update_meta(init_from=str(src), init_parts=self.cfg.init_parts)
        self.stop.check("before the training loop: no checkpoint (resume starts the run over)")
        self.store.set_status("running")
        self.t0 = time.perf_counter()
        row: dict[str, float] = {}
        try:
            with self.progress:
                row = self._loop()
        except (RunPruned, KeyboardInterrupt):
            self._checkpoint()  # a pruned or interrupted run can be resumed or inspected
            raise
        self._checkpoint()
        self._record_stop()
        self.store.set_status("completed")
        return row

    def _over_budget(self) -> bool:
        """budget.seconds of training time reached (counted across resumes through wall_offset)."""
        limit = self.cfg.budget.seconds
        return limit is not None and self.wall_offset + time.perf_counter() - self.t0 >= limit

    def _record_stop(self) -> None:
        """Why the run ended (budget or steps) and, on CUDA, its peak GPU memory."""
        fields: dict[str, Any] = {"stopped_by": self.stopped_by or "steps"}
        if self.objs.device.type == "cuda":
            fields["peak_gpu_memory_bytes"] = int(torch.cuda.max_memory_allocated(self.objs.device))
            # what the process held from the card: tensors plus the allocator's cache and graph pools
            fields["peak_gpu_reserved_bytes"] = int(torch.cuda.max_memory_reserved(self.objs.device))
            physics = getattr(self.objs.env, "physics", None)  # the Go2 env's backend (gym envs: none)
            sim = physics.peak_memory_bytes() if physics is not None else None
            if sim is not None:
                fields["peak_physics_gpu_bytes"] = sim
        self.store.update_meta(**fields)

    def _loop(self) -> dict[str, float]:
        cfg, learner = self.cfg, self.learner
        next_log = _next_multiple(learner.step, cfg.log.interval)
        next_ckpt = _next_multiple(learner.step, cfg.log.checkpoint_interval)
        next_eval = _next_multiple(learner.step, cfg.eval.interval) if cfg.eval.interval > 0 else math.inf
        row: dict[str, float] = {}
        self.stopped_by = "budget" if self._over_budget() else None  # resumed past its budget
        while learner.step < self.total_steps and self.stopped_by is None:
            self.stop.check(f"at step {learner.step}")
            self.lock.refresh()  # rate-limited heartbeat: a host clock read, no device sync
            try:
                learner.iterate()
            except NonFiniteActionError as e:
                raise TrainingDiverged(
                    f"the policy's actions became NaN or inf at step {learner.step} ({e}); "
                    "the losses before it are in metrics.csv"
                ) from None
            self.progress.advance(learner.step)
            if self._over_budget():  # decided once per iteration: the last one logs and evaluates
                self.stopped_by = "budget"
            done = learner.step >= self.total_steps or self.stopped_by is not None
            extra = {}
            if learner.step >= next_eval or (done and cfg.eval.interval > 0):
                extra["eval_return"] = self._evaluate()
                next_eval = _next_multiple(learner.step, cfg.eval.interval)
            if learner.step >= next_log or done or extra:
                row = self._log(extra)
                next_log = _next_multiple(learner.step, cfg.log.interval)
            if learner.step >= next_ckpt and not done:
                self._checkpoint()
                next_ckpt = _next_multiple(learner.step, cfg.log.checkpoint_interval)
        return row

    def _log(self, extra: dict[str, float]) -> dict[str, float]:
        step = self.learner.step
        wall = self.wall_offset + time.perf_counter() - self.t0
        metrics = self.learner.metrics.pop()
        self.episodes += int(self.learner.metrics.last_counts.get("episode_return", 0))
        prev = self.writer.rows[-1] if self.writer.rows else None
        rate = (
            ((step - prev["step"]) * self.n / max(wall - prev["wall_time"], 1e-9))
            if prev
            else step * self.n / max(wall, 1e-9)
        )
        row = {
            "step": step,
            "env_steps": step * self.n,
            "episodes": self.episodes,
            "wall_time": round(wall, 3),
            "steps_per_s": round(rate, 1),
            **metrics,
            **_env_stats(self.learner.env),
            **extra,
        }
        self.writer.append(row)
        self.progress.show(row)
        if self.tb is not None:
            for k, v in row.items():
                if k not in ("step",):
                    self.tb.add_scalar(k, v, step)
            self.tb.flush()
        for cb in self.callbacks:
            cb.on_log(step, row)
        bad = non_finite_losses(metrics)
        if bad:  # the row is written first: it shows the blow-up
            raise TrainingDiverged(
                f"training diverged at step {step}: " + ", ".join(f"{k} = {v}" for k, v in bad.items())
            )
        return row

    def _evaluate(self) -> float:
        from ampbench.composition.evaluate import mean_episode_return

        if self.eval_env is None:
            n = max(1, min(self.cfg.eval.episodes, 16))
            self.eval_env = build_env(
                self.cfg, self.objs.device, self.objs.motion_lib, n=n, seed=self.cfg.seed + 10_000
            )
        return mean_episode_return(
            self.eval_env, self.learner.policy(), self.cfg.eval.episodes, self.cfg.eval.max_steps
        )

    def _checkpoint(self) -> None:
        """Save, unless a parameter is NaN or inf: then the last finite checkpoint stays."""
        wall = self.wall_offset + time.perf_counter() - self.t0
        learner_state = self.learner.state_dict()
        bad = non_finite_entry(learner_state)
        if bad is not None:
            raise TrainingDiverged(
                f"training diverged by step {self.learner.step}: {bad} holds NaN or inf; "
                "the last finite checkpoint is kept"
            )
        self.store.save_checkpoint(
            {
                "learner": learner_state,
                "trainer": {
                    "step": self.learner.step,
                    "wall_time": wall,
                    "episodes": self.episodes,
                    "torch_rng": torch.get_rng_state(),
                },
            }
        )
        self.lock.refresh()

    def _restore(self, state: dict[str, Any]) -> None:
        load_learner_state(self.learner, state, self.store.checkpoint_path)
        tr = state.get("trainer")
        if not isinstance(tr, dict) or "step" not in tr:
            raise UserError(f"corrupt checkpoint {self.store.checkpoint_path}: no 'trainer' step")
        self.learner.step = int(tr["step"])
        self.wall_offset = float(tr.get("wall_time", 0.0))
        self.episodes = int(tr.get("episodes", 0))
        if "torch_rng" in tr:
            torch.set_rng_state(tr["torch_rng"])
        self.writer.truncate_after(self.learner.step)


def _env_stats(env) -> dict[str, float]:
    """Terrain-curriculum level shares and the exploded-world count, where the env has them."""
    out: dict[str, float] = {}
    if hasattr(env, "level_distribution"):
        shares = env.level_distribution().tolist()
        if len(shares) > 1:
            out.update({f"terrain_level_{i}": v for i, v in enumerate(shares)})
            out["terrain_level_mean"] = float(sum(i * v for i, v in enumerate(shares)))
    if hasattr(env, "bad_world_count"):
        count = env.bad_world_count
        out["bad_worlds"] = float(count() if callable(count) else count)
    return out


def _next_multiple(step: int, every: int) -> int:
    return (step // every + 1) * every if every > 0 else math.inf  # type: ignore[return-value]


def _tensorboard(path: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError as e:
        raise UserError(
            "log.tensorboard=true needs the tensorboard package: pip install 'ampbench[tensorboard]'"
        ) from e
    return SummaryWriter(str(path / "tensorboard"))
