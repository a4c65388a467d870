"""The training driver: runs a learner inside a run folder, logging, checkpointing, evaluating."""

from __future__ import annotations

import contextlib
import math
import signal
import threading
import time
import traceback
from pathlib import Path
from typing import Any, Iterable, Protocol

import torch
from omegaconf import DictConfig

from ampbench import provenance
from ampbench.builders import build_env, build_run, resolve_device
from ampbench.envs.errors import NonFiniteActionError
from ampbench.errors import RunPruned, TrainingDiverged, UserError
from ampbench.progress import TrainProgress
from ampbench.runstore import RunStore
from ampbench.warmstart import warm_start


class Callback(Protocol):
    def on_log(self, step: int, row: dict[str, float]) -> None: ...


def train_run(cfg: DictConfig, run_dir: Path, callbacks: Iterable[Callback] = (),
              quiet: bool = False, overrides: list[str] | None = None) -> dict[str, float]:
    """Train one run into ``run_dir`` (resuming it when ``cfg.resume``); returns the last row.

    ``overrides`` (the job's Hydra overrides) are kept in meta.json, so that `ampbench resume`
    and `ampbench eval` compose exactly the same typed config again.
    """
    run_dir = Path(run_dir)
    store = RunStore(run_dir)
    device = resolve_device(cfg)
    if cfg.resume:
        if not store.exists():
            raise UserError(f"cannot resume {run_dir}: no run there")
        state = store.load_checkpoint() if store.checkpoint_path.exists() else None
        store.update_meta(resumed_at=time.time(), command=provenance.command())
    else:
        state = None
        meta = provenance.collect(str(device))
        store = RunStore.create(run_dir, cfg, {**meta, "overrides": list(overrides or []),
                                               "experiment": cfg.experiment, "seed": cfg.seed,
                                               "tags": dict(cfg.tags)})
    try:  # the folder exists from here on: a failure while building is recorded too
        objs = build_run(cfg)
    except BaseException as e:
        store.set_status("failed", error=f"{type(e).__name__}: {e}")
        raise
    trainer = _Trainer(cfg, store, objs, list(callbacks), quiet)
    with _sigterm_as_interrupt():
        return trainer.run(state)


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """SIGTERM (timeout, SLURM pre-emption, kill) checkpoints and ends as `interrupted`."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


class _Trainer:
    def __init__(self, cfg: DictConfig, store: RunStore, objs, callbacks: list, quiet: bool) -> None:
        self.cfg, self.store, self.objs, self.callbacks = cfg, store, objs, callbacks
        self.learner = objs.learner
        self.n = self.learner.num_envs
        self.total_steps = max(1, math.ceil(cfg.total_env_steps / self.n))  # vectorised steps
        self.writer = store.metrics_writer()
        self.wall_offset = 0.0
        self.episodes = 0              # finished training episodes, cumulative
        self.progress = TrainProgress(self.total_steps, self.n, enabled=cfg.log.progress and not quiet)
        self.tb = _tensorboard(store.path) if cfg.log.tensorboard else None
        self.eval_env = None

    def run(self, state: dict[str, Any] | None) -> dict[str, float]:
        if state is not None:
            self._restore(state)
        elif self.cfg.resume:  # killed before its first checkpoint: start over, rows included
            self.writer.truncate_after(0)
        elif self.cfg.init_from:
            src = warm_start(self.learner, self.cfg.init_from, self.cfg.seed, self.cfg.init_parts)
            self.store.update_meta(init_from=str(src), init_parts=self.cfg.init_parts)
        self.store.set_status("running")
        self.t0 = time.perf_counter()
        row: dict[str, float] = {}
        try:
            with self.progress:
                row = self._loop()
            self._checkpoint()
        except RunPruned:
            self._checkpoint()
            self.store.set_status("pruned")
            raise
        except KeyboardInterrupt:
            self._checkpoint()
            self.store.set_status("interrupted")
            raise
        except BaseException as e:
            self.store.set_status("failed", error=f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=8)}")
            raise
        self.store.set_status("completed")
        return row

    def _loop(self) -> dict[str, float]:
        cfg, learner = self.cfg, self.learner
        next_log = _next_multiple(learner.step, cfg.log.interval)
        next_ckpt = _next_multiple(learner.step, cfg.log.checkpoint_interval)
        next_eval = _next_multiple(learner.step, cfg.eval.interval) if cfg.eval.interval > 0 else math.inf
        row: dict[str, float] = {}
        while learner.step < self.total_steps:
            try:
                learner.iterate()
            except NonFiniteActionError as e:
                raise TrainingDiverged(f"the policy's actions became NaN or inf at step {learner.step} ({e}); "
                                       "the losses before it are in metrics.csv") from None
            self.progress.advance(learner.step)
            done = learner.step >= self.total_steps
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
        rate = ((step - prev["step"]) * self.n / max(wall - prev["wall_time"], 1e-9)) if prev else step * self.n / max(wall, 1e-9)
        row = {"step": step, "env_steps": step * self.n, "episodes": self.episodes, "wall_time": round(wall, 3),
               "steps_per_s": round(rate, 1), **metrics, **_env_stats(self.learner.env), **extra}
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
        if bad:   # the row is written first: it shows the blow-up
            raise TrainingDiverged(f"training diverged at step {step}: " +
                                   ", ".join(f"{k} = {v}" for k, v in bad.items()))
        return row

    def _evaluate(self) -> float:
        from ampbench.evaluate import mean_episode_return

        if self.eval_env is None:
            n = max(1, min(self.cfg.eval.episodes, 16))
            self.eval_env = build_env(self.cfg, self.objs.device, self.objs.motion_lib, n=n,
                                      seed=self.cfg.seed + 10_000)
        return mean_episode_return(self.eval_env, self.learner.policy(), self.cfg.eval.episodes,
                                   self.cfg.eval.max_steps)

    def _checkpoint(self) -> None:
        wall = self.wall_offset + time.perf_counter() - self.t0
        self.store.save_checkpoint({
            "learner": self.learner.state_dict(),
            "trainer": {"step": self.learner.step, "wall_time": wall, "episodes": self.episodes,
                        "torch_rng": torch.get_rng_state()},
        })

    def _restore(self, state: dict[str, Any]) -> None:
        self.learner.load_state_dict(state["learner"], parts="all")
        tr = state["trainer"]
        self.learner.step = int(tr["step"])
        self.wall_offset = float(tr["wall_time"])
        self.episodes = int(tr.get("episodes", 0))
        torch.set_rng_state(tr["torch_rng"])
        self.writer.truncate_after(self.learner.step)


def non_finite_losses(metrics: dict[str, float]) -> dict[str, float]:
    """The ``loss*`` entries of a metrics row that are NaN or inf (a diverged learner)."""
    return {k: v for k, v in metrics.items() if k.startswith("loss") and not math.isfinite(v)}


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
        raise UserError("log.tensorboard=true needs the tensorboard package: "
                        "pip install 'ampbench[tensorboard]'") from e
    return SummaryWriter(str(path / "tensorboard"))
