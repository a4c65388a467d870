"""`ampbench run [overrides]`: one run per seed (and per value of any swept override)."""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from pathlib import Path

from omegaconf import DictConfig

from ampbench.core.errors import UserError

NAME = "run"
HELP = "train: one run per seed / swept value, e.g. `ampbench run algo=sac_amp terrain=wave seed=0..4`"
DESCRIPTION = """Compose the config from Hydra overrides and train.

  ampbench run                                  the default (AMP+SAC, Go2, flat; small settings without a GPU)
  ampbench run algo=ppo_amp terrain=wave seed=0..4      5 runs, seeds 0 to 4 (inclusive)
  ampbench run seed=0,3,7 algo.batch_size=4096,8192      every combination (6 runs)
  ampbench run env=gym env.id=Pendulum-v1 algo=sac total_env_steps=15000
  ampbench run experiment=NAME ... resume=true           continue runs from their last checkpoint
  ampbench run init_from=runs/<experiment or run> ...    warm start (init_parts=actor|all)

Groups: algo (sac_amp ppo_amp sac ppo), env (go2 gym), terrain (flat wave wave_curriculum),
motion (walk_trot walk trot), backend (auto mujoco mjwarp), replay (uniform prioritized
recent), launcher (local joblib slurm), scale (full cpu: sizes), preset (default paper:
settings, docs/reproducing.md). Keys: see docs/config-reference.md.
Runs go to runs/<experiment>/<swept overrides>/ (runs_dir=, experiment=)."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    # REMAINDER so that --quiet may stand anywhere among the overrides (taken out in main).
    p.add_argument(
        "overrides",
        nargs=argparse.REMAINDER,
        help="Hydra overrides (key=value, group=option, key=a,b, seed=A..B)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar: one log line per metrics row")
    # Hydra's habits: --cfg job prints the composed config; -m is accepted (every run is a multirun)
    p.add_argument(
        "--cfg", choices=["job"], default=None, help="print the composed config of each job, train nothing"
    )
    p.add_argument(
        "--dry-run", action="store_true", help="print the planned run folders, train and write nothing"
    )
    p.add_argument(
        "-m", "--multirun", action="store_true", help="accepted for Hydra's habit; runs are always a multirun"
    )
    p.add_argument(
        "--allow-changes",
        action="store_true",
        help="with resume=true: accept overrides that differ from the stored run's (recorded in meta.json)",
    )


@dataclass
class Plan:
    jobs: list[list[str]]  # concrete overrides per job (used for validation and resume)
    sweep: list[str]  # Hydra sweep overrides (seed always swept)
    fixed_keys: list[str]
    configs: list[DictConfig]
    run_dirs: list[Path]

    @property
    def experiment_dir(self) -> Path:
        return self.run_dirs[0].parent


def plan(overrides: list[str]) -> Plan:
    """Expand, compose and check every job before anything is written."""
    from ampbench.composition.compose import compose_run, expand_ranges, split_sweeps
    from ampbench.composition.launchers import run_dir_of, run_name_for

    overrides = _with_scale(expand_ranges(list(overrides)))
    if not any(o.startswith("seed=") for o in overrides):
        overrides.append("seed=0")
    fixed, swept_keys, jobs = split_sweeps(overrides)
    cfg0 = compose_run(jobs[0])
    if not any(o.startswith("experiment=") for o in fixed):
        name = f"{cfg0.algo.name}-{_task_name(cfg0)}-{time.strftime('%Y%m%d-%H%M%S')}"
        fixed.append(f"experiment={name}")
        jobs = [j + [f"experiment={name}"] for j in jobs]
    sweep = [o for o in overrides if not o.startswith("experiment=")] + [
        f for f in fixed if f.startswith("experiment=")
    ]
    if "seed" not in swept_keys:
        seed = next(o for o in overrides if o.startswith("seed=")).split("=", 1)[1]
        sweep = [o for o in sweep if not o.startswith("seed=")] + [f"seed=choice({seed})"]
        swept_keys.append("seed")
    fixed_keys = [o.split("=", 1)[0].lstrip("+~") for o in fixed if not o.startswith("seed=")]
    configs, dirs = [], []
    for job in jobs:
        # the folder name Hydra's job gets too (hydra_job: run_name_for over the same exclusions)
        cfg = compose_run(job + [f"run_name='{run_name_for(job, fixed_keys + ['experiment'])}'"])
        run_dir = run_dir_of(cfg)
        if run_dir in dirs:  # e.g. key=a and key=a,b both given: the fixed one names no folder
            raise UserError(f"two runs of this command would share {run_dir}: give each swept key once")
        _check_run_dir(cfg, run_dir)
        if cfg.resume:  # differing overrides: refused (exit 2) with the diff, unless run.allow_changes
            from ampbench.core.runstore import RunStore, check_resume_overrides

            check_resume_overrides(RunStore(run_dir), job, cfg.run.allow_changes)
        configs.append(cfg)
        dirs.append(run_dir)
    return Plan(jobs, sweep, fixed_keys, configs, dirs)


def _with_scale(overrides: list[str]) -> list[str]:
    from ampbench.composition.launchers import with_default_scale

    return with_default_scale(overrides)


def _task_name(cfg: DictConfig) -> str:
    return cfg.terrain.name if cfg.env.name == "go2" else cfg.env.id.replace("/", "_") or cfg.env.name


def _check_run_dir(cfg: DictConfig, run_dir: Path) -> None:
    from ampbench.core.runstore import RunStore

    from ampbench.core.runlock import ensure_free

    store = RunStore(run_dir)
    ensure_free(run_dir, cfg.run.lock_stale_s)  # another live writer: exit 2 naming it, at once
    if cfg.resume and not store.exists():
        raise UserError(f"resume=true but there is no run at {run_dir}")
    if cfg.resume and store.checkpoint_path.exists():  # none: killed before it, started over
        store.load_checkpoint()  # a corrupt checkpoint fails here, before anything runs
    elif store.exists():
        raise UserError(
            f"run folder {run_dir} exists: pass resume=true to continue it, or choose another experiment="
        )
    from ampbench.composition.builders import resolve_device

    resolve_device(cfg)  # backend=mjwarp without CUDA, cuda:N on a CPU machine: fail before launching
    if cfg.init_from:
        from ampbench.composition.warmstart import resolve_init_from

        resolve_init_from(cfg.init_from, cfg.seed, cfg.runs_dir)


def main(args: argparse.Namespace) -> int:
    from ampbench.commands.hydra_job import launch
    from ampbench.core.runstore import RunStore

    overrides, flags = _take_flags(args)
    quiet = args.quiet or "--quiet" in flags
    overrides += ["log.progress=false"] if quiet else []
    overrides += ["run.allow_changes=true"] if args.allow_changes or "--allow-changes" in flags else []
    p = plan(overrides)
    if args.cfg == "job" or "--cfg=job" in flags or args.dry_run or "--dry-run" in flags:
        return _show_plan(p, show_config=args.cfg == "job" or "--cfg=job" in flags)
    print(f"ampbench: {len(p.jobs)} run(s) in {p.experiment_dir}")
    slots = packing_slots(p)
    if slots:
        run_packed(p, slots)
    else:
        launch(p.sweep, p.fixed_keys, p.configs[0], n_jobs=len(p.jobs))
    statuses = {d.name: RunStore(d).meta().get("status", "failed") for d in p.run_dirs}
    for name, status in statuses.items():
        print(f"  {name}: {status}")
    _print_next_steps(p)
    return 0 if all(s == "completed" for s in statuses.values()) else 1


def packing_slots(p: Plan) -> list:
    """run.max_parallel (CPU) / run.runs_per_gpu (CUDA) above 1: the study's slots (study_slots.slots_for),
    after its memory check; [] = Hydra's launcher as usual."""
    import torch

    from ampbench.commands.study_slots import check_memory, gpu_free_bytes, slots_for

    rc, cuda = p.configs[0].run, torch.cuda.is_available()
    for key in ("max_parallel", "runs_per_gpu"):
        if rc[key] < 1:
            raise UserError(f"run.{key}={rc[key]}: must be >= 1")
    knob = "run.runs_per_gpu" if cuda else "run.max_parallel"
    if (rc.runs_per_gpu if cuda else rc.max_parallel) <= 1 or len(p.jobs) <= 1:
        return []
    if p.configs[0].launcher.name != "local":
        raise UserError(
            f"{knob} runs the runs on this machine; launcher={p.configs[0].launcher.name} "
            "launches them itself: choose one"
        )
    slots = slots_for(rc.max_parallel, rc.runs_per_gpu, None)
    check_memory(
        rc.runs_per_gpu,
        sorted({s.gpu for s in slots if s.gpu is not None}),
        lambda: _run_peak(p),
        gpu_free_bytes,
        knob,
    )
    return slots


def _run_peak(p: Plan):
    """The largest peak of this multirun's finished runs (resume=true), else a probe of each
    distinct config (the jobs' overrides without the seed)."""
    from ampbench.commands.study_slots import PROBE_SECONDS, probe_peak, recorded_peak

    found = recorded_peak(p.run_dirs)
    if found is not None:
        return found, "the largest peak its finished runs recorded"
    firsts = {tuple(o for o in job if not o.startswith("seed=")): job for job in reversed(p.jobs)}
    return max(probe_peak(job) for job in firsts.values()), f"a {PROBE_SECONDS:.0f}-s probe of the config"


def run_packed(p: Plan, slots: list) -> None:
    """Every job in its own `python -m ampbench.commands.cmd_run` process (its output in <run>/console.log),
    as many at once as slots, each pinned to its slot's card; Ctrl-C stops them gracefully (each
    checkpoints and ends interrupted)."""
    import sys

    from ampbench.commands.study_slots import start_process

    queue = list(range(len(p.jobs)))
    try:
        while queue or any(s.proc is not None for s in slots):
            for s in slots:
                if s.proc is not None and s.proc.poll() is not None:
                    print(f"ampbench: {p.run_dirs[s.run]} ended (exit {s.proc.returncode})", flush=True)
                    s.proc = s.run = None
                if s.proc is None and queue:
                    s.run = queue.pop(0)
                    argv = [
                        sys.executable,
                        "-m",
                        "ampbench.commands.cmd_run",
                        p.run_dirs[s.run].name,
                        *p.jobs[s.run],
                    ]
                    p.run_dirs[s.run].mkdir(parents=True, exist_ok=True)
                    # a log of its own: k runs' lines on one terminal would interleave, unnamed
                    s.proc = start_process(s, argv, p.run_dirs[s.run] / "console.log")
                    where = f" on GPU {s.gpu}" if s.gpu is not None else ""
                    print(f"ampbench: start {p.run_dirs[s.run]}{where} (pid {s.proc.pid})", flush=True)
            time.sleep(0.5)
    except KeyboardInterrupt:
        live = [s for s in slots if s.proc is not None]
        for s in live:
            s.proc.terminate()
        for s in live:
            s.proc.wait()
        raise


def train_one(run_name: str, overrides: list[str]) -> int:
    """One job of a packed multirun (or the memory probe), in its own process: 0 when completed."""
    from ampbench.composition.compose import compose_run
    from ampbench.composition.launchers import train_job
    from ampbench.core.plugins import load_plugins

    load_plugins()
    job = [*overrides, f"run_name='{run_name}'"]
    return 0 if train_job(job, cfg=compose_run(job)) == "completed" else 1


def _job_main(argv: list[str]) -> int:
    import sys

    if len(argv) < 1:
        print("usage: python -m ampbench.commands.cmd_run <run name> <overrides>", file=sys.stderr)
        return 2
    try:
        return train_one(argv[0], argv[1:])
    except UserError as e:
        print(f"ampbench: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except Exception as e:  # the run's meta.json holds the details where the run got that far
        print(f"ampbench: {argv[0]} failed: {type(e).__name__}: {e}", file=sys.stderr)
        return 1


_FLAGS = ("--quiet", "--dry-run", "-m", "--multirun", "--cfg=job", "--allow-changes")


def _take_flags(args: argparse.Namespace) -> tuple[list[str], set[str]]:
    """Overrides without the options REMAINDER swallowed after the first override (``--cfg job`` too)."""
    overrides, flags, items = [], set(), list(args.overrides)
    while items:
        o = items.pop(0)
        if o == "--cfg":
            value = items.pop(0) if items else ""
            if value != "job":
                raise UserError(
                    f"--cfg {value}: only --cfg job is supported (the composed config of each job)"
                )
            flags.add("--cfg=job")
        elif o in _FLAGS:
            flags.add(o)
        elif o.startswith("-"):
            raise UserError(f"unknown option {o}: see `ampbench run --help`")
        else:
            overrides.append(o)
    return overrides, flags


def _show_plan(p: Plan, show_config: bool) -> int:
    """--cfg job / --dry-run: what `run` would do; nothing trains, nothing is written."""
    from omegaconf import OmegaConf

    from ampbench.composition.compose import override_files

    print(f"ampbench: {len(p.jobs)} run(s) planned in {p.experiment_dir} (dry run: nothing written)")
    for cfg, run_dir, job in zip(p.configs, p.run_dirs, p.jobs):
        print(f"  {run_dir}")
        if show_config:
            files = ", ".join(override_files(job)) or "none"
            print(f"# config of {run_dir}\n# override files applied: {files}\n{OmegaConf.to_yaml(cfg)}")
    return 0


def _print_next_steps(p: Plan) -> None:
    """What users do with a finished run next: its report, a rollout, a viewer recording."""
    exp, first = p.experiment_dir, p.run_dirs[0]
    print("next steps:")
    print(f"  ampbench report {exp}          # report.html / report.md of the experiment")
    if p.configs[0].env.name == "go2":
        print(f"  ampbench eval {first}        # deterministic rollout into eval.npz")
        print(f"  ampbench view {first}        # rerun recording (view.rrd)")


if __name__ == "__main__":
    import sys

    sys.exit(_job_main(sys.argv[1:]))
