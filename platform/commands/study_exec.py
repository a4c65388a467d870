"""Executing a study's plan: one process per run, in dependency order, never a run twice.

Each run is trained (or resumed) and evaluated by ``python -m ampbench.commands.study_job <study> <id>``
in its own process, so that a SIGKILL of the study leaves every run resumable; the study
only decides what starts when. Before starting a run it asks who owns the run folder
(``run_owner``): a live process of an earlier, killed study command is waited for, not doubled.
"""

from __future__ import annotations

import json
import shutil
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from fnmatch import fnmatch
from pathlib import Path
from typing import Any, Callable, Optional

from ampbench.core.runlock import DEFAULT_STALE_S, owner, pid_alive, proc_start
from ampbench.core.runstore import RunStore, atomic_write_text, read_json_or_empty
from ampbench.commands.study import RunSpec, StudyPlan
from ampbench.commands.study_slots import Slot, make_slots, start_process

JOB_FILE = "study_job.json"  # who runs a study's run: host, pid, start, exit code
DONE, FAILED, BLOCKED, PENDING, RUNNING = "done", "failed", "blocked", "pending", "running"
INTERRUPTED, NOT_SELECTED = "interrupted", "not selected"


def _alive(pid: int, start: str) -> bool:
    """The run lock's liveness test, and a zombie (exited, not yet reaped by its new parent) is gone."""
    if not pid_alive(pid):
        return False
    try:
        if Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z":
            return False
    except (OSError, IndexError):
        pass
    now = proc_start(pid)
    return not (start and now and now != start)


def run_owner(run_dir: Path) -> Optional[str]:
    """Who is running this run now (a description), or None: the one place that decides.

    The study's own job file names the process it started; the run's writer lock
    (ampbench.core.runlock, where present) names the trainer, also one started by hand.
    """
    from ampbench.commands.study_submit import submission_owner

    job = read_job(run_dir)
    queued = submission_owner(run_dir, job)  # launcher=slurm: a job queued or running anywhere
    if queued is not None:
        return queued
    if job and job.get("exit_code") is None and job.get("host") == socket.gethostname():
        if _alive(int(job.get("pid", 0)), job.get("proc_start", "")):
            return f"pid {job['pid']}"
    # another host's process (a shared folder) shows only through the lock's heartbeat
    lock = owner(run_dir)
    if lock is not None and lock.stale_reason(DEFAULT_STALE_S) is None:
        return lock.describe()
    return None


def read_job(run_dir: Path) -> dict:
    return read_json_or_empty(Path(run_dir) / JOB_FILE)


def _write_job(run_dir: Path, **fields) -> None:
    atomic_write_text(Path(run_dir) / JOB_FILE, json.dumps({**read_job(run_dir), **fields}))


def run_state(plan: StudyPlan, run: RunSpec) -> str:
    """pending (to start or resume), running (someone owns it), done, failed."""
    d = plan.run_dir(run)
    if run_owner(d) is not None:
        return RUNNING
    status = RunStore(d).meta().get("status") if d.exists() else None
    if status == "completed":
        return DONE if (not run.rollout or (d / "eval.npz").is_file()) else PENDING
    if status in ("failed", "diverged", "pruned"):
        return FAILED
    code = read_job(d).get("exit_code")
    if code is not None and code > 0 and status != "interrupted":
        return FAILED  # the job ended badly without a status (e.g. its config failed to build)
    return PENDING  # new, interrupted, or killed by a signal (status still `running`): resume


def retry(plan: StudyPlan, run: RunSpec) -> None:
    """Move a failed run aside (kept under <study>/.failed/) so that it starts over."""
    d = plan.run_dir(run)
    dest = plan.folder / ".failed" / f"{run.id.replace('/', '__')}-{time.strftime('%Y%m%d-%H%M%S')}"
    dest.parent.mkdir(parents=True, exist_ok=True)
    shutil.move(str(d), str(dest))


@dataclass
class Scheduler:
    plan: StudyPlan
    log: Callable[[str], None] = print
    slots: list[Slot] = field(default_factory=list)
    stopped: set[str] = field(default_factory=set)  # ended badly in this invocation: not restarted
    only: Optional[list[str]] = None  # shell patterns of the run ids to execute
    on_poll: Optional[Callable[[], None]] = None  # called once per poll (the live status table)
    executor: Any = None  # launcher=slurm: submitit's executor
    cluster: str = ""  # its kind: slurm or local

    def _setup(self) -> None:
        """Slots of this machine (make_slots), or, with launcher=slurm, submissions: one slot per run
        (the cluster queues them), study.max_parallel on submitit's local executor (this machine)."""
        lc = None
        if self.plan.launcher and self.plan.runs:
            from ampbench.commands.study_submit import launcher_config, make_executor

            lc = launcher_config(self.plan.runs[0].overrides, self.plan.launcher)
        if lc is None or lc.name != "slurm":
            self.slots = self.slots or make_slots(self.plan, self.only)
            return
        self.executor, self.cluster = make_executor(lc, self.plan.folder, self.plan.cfg.name)
        n = self.plan.cfg.max_parallel if lc.local_executor else len(self.plan.runs)
        self.slots = self.slots or [Slot() for _ in range(n)]

    def _start(self, pairs: list[tuple[Slot, RunSpec]]) -> None:
        """Start these runs: a process per slot, or one batch of submitit jobs (a SLURM job array)."""
        if self.executor is None:
            for slot, run in pairs:
                self._spawn(slot, run)
            return
        from ampbench.commands.study_submit import submit

        jobs = submit(self.executor, self.cluster, self.plan.folder, [r.id for _, r in pairs])
        for (slot, run), job in zip(pairs, jobs):
            slot.proc, slot.run = job, run
            self.log(f"start {run.id} ({job.pid})")

    def _spawn(self, slot: Slot, run: RunSpec) -> None:
        d = self.plan.run_dir(run)
        d.mkdir(parents=True, exist_ok=True)
        slot.proc = start_process(
            slot,
            [sys.executable, "-m", "ampbench.commands.study_job", str(self.plan.folder), run.id],
            d / "study_job.log",
        )
        slot.run = run
        _write_job(
            d,
            host=socket.gethostname(),
            pid=slot.proc.pid,
            proc_start=proc_start(slot.proc.pid),
            started=time.time(),
            exit_code=None,
            gpu=slot.gpu,
        )
        where = f" on GPU {slot.gpu}" if slot.gpu is not None else ""
        self.log(f"start {run.id}{where} (pid {slot.proc.pid})")

    def _reap(self) -> None:
        for slot in self.slots:
            if slot.proc is not None and slot.proc.poll() is not None:
                code = slot.proc.returncode
                self._record_exit(slot, code)
                if code != 0:
                    self.stopped.add(slot.run.id)
                self.log(
                    f"{'done' if code == 0 else 'stopped'} {slot.run.id} (exit {code}, "
                    f"{RunStore(self.plan.run_dir(slot.run)).meta().get('status', 'no status')})"
                )
                slot.proc = slot.run = None

    def _record_exit(self, slot: Slot, code: int) -> None:
        d = self.plan.run_dir(slot.run)
        if self.executor is None:
            _write_job(d, exit_code=code, ended=time.time())
            return
        # a submitted job's process records its own exit code; one that died before it could not
        job_id, rec = str(slot.proc.job.job_id), read_job(d)
        if rec.get("job_id") != job_id or rec.get("exit_code") is None:
            _write_job(d, job_id=job_id, exit_code=code, ended=time.time())

    def run(self) -> dict[str, str]:
        """Run every run of the plan that is not done; returns each run's final state.

        Ctrl-C (or SIGTERM, turned into KeyboardInterrupt by the command) stops the study's runs
        gracefully: each checkpoints and ends `interrupted`, resumed by the next study command.
        """
        self._setup()
        try:
            return self._loop()
        except KeyboardInterrupt:
            live = [s for s in self.slots if s.proc is not None]
            if self.cluster == "slurm":  # jobs on the cluster go on; the next invocation waits for them
                self.log(f"{len(live)} SLURM job(s) go on; run the command again to follow them")
                raise
            self.log(f"stopping {len(live)} run(s): each checkpoints and ends interrupted")
            for s in live:
                s.proc.send_signal(signal.SIGTERM)
            for s in live:
                try:
                    s.proc.wait(timeout=300)
                except subprocess.TimeoutExpired:
                    s.proc.kill()
            self._reap()
            raise

    def _loop(self) -> dict[str, str]:
        runs = [r for r in self.plan.runs if not self.only or any(fnmatch(r.id, p) for p in self.only)]
        by_id = self.plan.by_id()
        waiting_noted: set[str] = set()
        while True:
            self._reap()
            mine = {s.run.id for s in self.slots if s.run is not None}
            states = {r.id: (RUNNING if r.id in mine else run_state(self.plan, r)) for r in runs}
            deps = {r.depends_on for r in runs if r.depends_on and r.depends_on not in states}
            for d in deps:  # outside --only: never started by this invocation
                states[d] = run_state(self.plan, by_id[d])
                states[d] = NOT_SELECTED if states[d] == PENDING else states[d]
            for i in self.stopped:  # killed or interrupted: a rerun resumes it, this one does not
                if states[i] == PENDING:
                    states[i] = INTERRUPTED
            for r in runs:  # a stage-2 run whose stage-1 run failed can never start
                dep = r.depends_on
                if (
                    states[r.id] == PENDING
                    and dep
                    and states.get(dep) in (FAILED, BLOCKED, INTERRUPTED, NOT_SELECTED)
                ):
                    states[r.id] = BLOCKED
            others = [i for i, s in states.items() if s == RUNNING and i not in mine]
            for i in others:
                if i not in waiting_noted:
                    self.log(f"wait {i}: run by {run_owner(self.plan.run_dir(by_id[i]))}")
                    waiting_noted.add(i)
            if not mine and not others and all(s != PENDING for s in states.values()):
                return {r.id: states[r.id] for r in runs}
            free = [s for s in self.slots if s.proc is None][: max(0, len(self.slots) - len(others))]
            ready = [
                r
                for r in runs
                if states[r.id] == PENDING and (r.depends_on is None or states[r.depends_on] == DONE)
            ]
            if free and ready:
                self._start(list(zip(free, ready)))
            if self.on_poll is not None:
                self.on_poll()
            time.sleep(self.plan.cfg.poll_s)
