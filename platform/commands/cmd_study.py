"""`ampbench study study=<name> [overrides]`: a whole experiment grid as one resumable command."""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from ampbench.core.errors import UserError

NAME = "study"
HELP = "run a study (arms x stages x seeds, evals, reports), resumable: `ampbench study study=smoke`"
DESCRIPTION = """Run every run of a study (platform/config/study/<name>.yaml) into
runs/studies/<name>/<stage>/<arm>/seed=<k>/, evaluate them, and build its reports.

  ampbench study study=smoke                       2 arms x 2 stages x 2 seeds on the CPU, minutes
  ampbench study study=paper_short study.runs_per_gpu=5
  ampbench study study=smoke backend=mujoco         other overrides go to every run (part of the plan)
  ampbench study study=paper_short --only 'flat/sac_amp/*'   a part of the plan (one device call)
  ampbench study study=paper launcher=slurm launcher.partition=gpu   runs as SLURM jobs (submitit)
  ampbench study status runs/studies/smoke         table of the study's runs

Running it again continues: completed runs are skipped, interrupted or killed ones resumed, runs
of a live earlier study command waited for; failed ones are rerun only with --retry-failed. A
plan that differs from the folder's study.yaml is refused (with the diff) unless --force.
A stage with init_from starts each run once the same arm's and seed's run of that stage completed.
See docs/studies.md."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "overrides", nargs="*", help="study=<name>, study.<key>=..., run overrides; or `status <folder>`"
    )
    p.add_argument(
        "--retry-failed",
        action="store_true",
        help="start failed runs over (the old folder is kept in .failed/)",
    )
    p.add_argument("--force", action="store_true", help="continue a study folder whose plan changed")
    p.add_argument("--no-report", action="store_true", help="do not build the study's reports")
    p.add_argument(
        "--only",
        action="append",
        default=None,
        metavar="PATTERN",
        help="run only runs whose id matches (shell pattern, e.g. 'flat/sac_amp/*'; repeatable); "
        "the plan stays whole",
    )


def main(args: argparse.Namespace) -> int:
    if args.overrides[:1] == ["status"]:
        if len(args.overrides) != 2:
            raise UserError("usage: ampbench study status <study folder>")
        return show_status(Path(args.overrides[1]))
    from ampbench.commands.study import build_plan, check_against_folder, validate, write_plan
    from ampbench.commands.study_exec import FAILED, Scheduler, retry, run_state

    plan = build_plan(list(args.overrides))
    validate(plan)
    check_against_folder(plan, args.force)
    plan.folder.mkdir(parents=True, exist_ok=True)
    if args.retry_failed:
        for run in plan.runs:
            if run_state(plan, run) == FAILED:
                retry(plan, run)
                _log(f"retry {run.id} (failed run moved to {plan.folder / '.failed'})")
    write_plan(plan)
    _log(f"study {plan.cfg.name}: {len(plan.runs)} runs in {plan.folder} (plan {plan.hash()})")
    previous = signal.signal(signal.SIGTERM, _interrupt)  # stop the runs gracefully, as Ctrl-C does
    try:
        if sys.stdout.isatty():  # the status table live; log lines print above it
            with LiveStatus(plan.folder) as live:
                states = Scheduler(plan, log=live.log, only=args.only, on_poll=live.refresh).run()
        else:  # a pipe or a file (a device call, nohup): plain log lines
            states = Scheduler(plan, log=_log, only=args.only).run()
    finally:
        signal.signal(signal.SIGTERM, previous)
    if not args.no_report:
        build_reports(plan, states)
    show_status(plan.folder)
    bad = {i: s for i, s in states.items() if s != "done"}
    if bad:
        failed = sorted(i for i, s in bad.items() if s == FAILED)
        hint = " (--retry-failed reruns the failed ones)" if failed else " (run the command again to resume)"
        print(
            f"ampbench: {len(bad)} of {len(states)} runs not done: "
            + ", ".join(f"{i} {s}" for i, s in sorted(bad.items()))
            + hint,
            file=sys.stderr,
        )
        return 1
    return 0


def _interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def _log(text: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {text}", flush=True)


def build_reports(plan, states: dict[str, str]) -> None:
    """Each report of the plan whose stages' runs are all done (reports/<name>/)."""
    from ampbench.analysis.config import AnalysisConfig
    from ampbench.analysis.report import build_report
    from ampbench.commands.study_exec import run_state

    for rep in plan.cfg.reports:
        stages = rep.stages or [s.name for s in plan.cfg.stages]
        runs = [r for r in plan.runs if r.stage in stages]
        if any((states[r.id] if r.id in states else run_state(plan, r)) != "done" for r in runs):
            _log(f"report {rep.name}: skipped, not every run of {', '.join(stages)} is done")
            continue
        out = plan.folder / "reports" / rep.name
        html = build_report(
            [plan.folder / s for s in stages],
            out,
            list(rep.metrics) or None,
            AnalysisConfig(),
            snapshots=rep.snapshots,
        )
        _log(f"report {rep.name}: {html}")


_COLUMNS = ("run", "stage", "arm", "seed", "status", "env steps", "tracking", "style", "wall s")


def status_rows(folder: Path) -> list[tuple[str, ...]]:
    """One row per run of the study folder's plan (see _COLUMNS)."""
    from ampbench.core.runstore import RunStore
    from ampbench.commands.study import read_plan_file, runs_of
    from ampbench.commands.study_exec import run_owner

    rows = []
    for run in runs_of(read_plan_file(folder)):
        d = folder / run.id
        store = RunStore(d)
        meta = store.meta() if d.exists() else {}
        try:
            last = store.metrics()[-1] if d.exists() and store.metrics() else {}
        except UserError:
            last = {}
        status = meta.get("status", "not started")
        if run_owner(d) is not None:
            status = "running"
        elif status == "running":
            status = "killed (resumable)"
        elif status == "completed" and run.rollout and not (d / "eval.npz").is_file():
            status = "completed, eval pending"
        rows.append(
            (
                run.id,
                run.stage,
                run.arm,
                str(run.seed),
                status,
                _fmt(last.get("env_steps")),
                _fmt(last.get("tracking_ratio")),
                _fmt(last.get("style_score")),
                _fmt(last.get("wall_time")),
            )
        )
    return rows


def status_table(folder: Path):
    """The study's runs as a rich Table (see _COLUMNS)."""
    from rich.table import Table

    table = Table(title=f"study {folder}")
    for col in _COLUMNS:
        table.add_column(
            col, justify="right" if col in ("seed", "env steps", "tracking", "style", "wall s") else "left"
        )
    for row in status_rows(folder):
        table.add_row(*row)
    return table


def show_status(folder: Path) -> int:
    from rich.console import Console

    Console(width=None if sys.stdout.isatty() else 200).print(status_table(folder))
    return 0


class LiveStatus:
    """The running study's status table, redrawn at each scheduler poll (rich.live.Live)."""

    def __init__(self, folder: Path, console=None):
        from rich.live import Live

        self.folder = folder
        # redrawn by refresh() only: the table reads every run's files, once per poll is enough
        self.live = Live(status_table(folder), console=console, auto_refresh=False, transient=True)

    def __enter__(self):
        self.live.__enter__()
        return self

    def __exit__(self, *exc):
        return self.live.__exit__(*exc)

    def log(self, text: str) -> None:
        self.live.console.print(f"[{time.strftime('%H:%M:%S')}] {text}", markup=False, highlight=False)

    def refresh(self) -> None:
        self.live.update(status_table(self.folder), refresh=True)


def _fmt(v) -> str:
    if v is None:
        return "-"
    return f"{v:.0f}" if float(v).is_integer() else f"{v:.3g}"
