"""A study's runs as submitit jobs: `launcher=slurm` (a SLURM cluster) or its local executor.

The study's scheduler (study_exec.Scheduler) decides what starts when, as it does for its own
processes; submitit submits and SLURM places. Each poll's ready runs go out as one
``executor.batch()`` (one job array on SLURM): the whole of stage 1 at the first poll, a
stage-2 run once its own seed's stage-1 run completed.

Why the study submits stage 2 itself rather than all at once with SLURM dependencies
(``--dependency=afterok:<id>`` through ``slurm_additional_parameters``): a rerun of the command
must continue a study whose stage-1 runs were started, or already completed, by an earlier
invocation, which leaves no job id to depend on; a stage-1 job that ends by its time limit
(resumed by the next invocation) would leave its stage-2 job waiting forever on a dependency
that is never satisfied; and the same dependency rule and owner bookkeeping as for local
processes is the code tested here through submitit's local executor. The cost: the study
command has to stay alive (a login node, tmux) for stage 2 to be submitted; killed, running
it again waits for the submitted jobs and goes on.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Optional

from ampbench.core.errors import UserError
from ampbench.core.runstore import read_json_or_empty

SUBMIT_FILE = "study_submit.json"  # the submission of a run: cluster, job id, submitit folder, time
# SLURM states of a job that still holds, or will hold, the run (squeue/sacct names)
_LIVE = {
    "PENDING",
    "RUNNING",
    "REQUEUED",
    "REQUEUE_HOLD",
    "REQUEUE_FED",
    "CONFIGURING",
    "COMPLETING",
    "SUSPENDED",
    "RESIZING",
    "STAGE_OUT",
    "SIGNALING",
    "RESV_DEL_HOLD",
}


def split_launcher(overrides: list[str]) -> tuple[list[str], list[str]]:
    """(overrides without launcher=..., the launcher=... / launcher.<key>=... ones).

    The launcher says how the study's runs are executed, not what they compute: it is kept out
    of the runs' overrides and of the plan's hash, like study.max_parallel.
    """
    keep, launcher = [], []
    for o in overrides:
        key = o.split("=", 1)[0].lstrip("+~")
        (launcher if key == "launcher" or key.startswith("launcher.") else keep).append(o)
    names = [o.split("=", 1)[1] for o in launcher if o.split("=", 1)[0].lstrip("+~") == "launcher"]
    bad = [n for n in names if n not in ("local", "slurm")]
    if bad:
        raise UserError(
            f"launcher={bad[0]}: a study starts its runs itself (study.max_parallel, "
            "study.runs_per_gpu) or submits them with launcher=slurm; choose local or slurm"
        )
    return keep, launcher


def launcher_config(run_overrides: list[str], launcher: list[str]):
    """The composed `launcher` group of the study (its run config with the launcher overrides)."""
    from ampbench.composition.launchers import compose_job

    return compose_job([*run_overrides, *launcher]).launcher


def make_executor(lc, folder: Path, name: str):
    """submitit's executor for the launcher settings (the keys Hydra's submitit launcher maps too)."""
    from ampbench.composition.launchers import _require

    _require("submitit", "launcher=slurm", "slurm")
    import submitit

    cluster = "local" if lc.local_executor else "slurm"
    executor = submitit.AutoExecutor(folder=str(Path(folder) / ".submitit" / "%j"), cluster=cluster)
    params = dict(
        name=f"ampbench-{name}",
        timeout_min=lc.timeout_min,
        cpus_per_task=lc.cpus_per_task,
        gpus_per_node=lc.gpus_per_node,
        mem_gb=lc.mem_gb,
    )
    if lc.partition:
        params["slurm_partition"] = lc.partition
    executor.update_parameters(**params)
    return executor, cluster


class SubmittedJob:
    """A submitit job as the scheduler sees a process: poll(), returncode, pid, send_signal()."""

    def __init__(self, job, run_dir: Path, cluster: str):
        self.job, self.run_dir, self.cluster = job, Path(run_dir), cluster
        self.returncode: Optional[int] = None

    @property
    def pid(self) -> str:
        return f"{self.cluster} job {self.job.job_id}"

    def poll(self) -> Optional[int]:
        if self.returncode is None and self.job.done():
            self.returncode = self._exit_code()
        return self.returncode

    def _exit_code(self) -> int:
        try:
            return int(self.job.result())
        except Exception:  # the job died without a result (killed, node lost, time limit)
            from ampbench.commands.study_exec import read_job

            rec = read_job(self.run_dir)
            if rec.get("job_id") == str(self.job.job_id) and rec.get("exit_code") is not None:
                return int(rec["exit_code"])
            return -int(signal.SIGKILL)  # as a killed process: resumed by the next invocation

    def send_signal(self, sig: int) -> None:
        """Stop the run gracefully: the local executor's controller forwards SIGTERM to the job;
        SLURM jobs are not cancelled (they go on; the next invocation waits for them)."""
        if self.cluster == "local":
            try:
                os.kill(int(self.job.job_id), sig)
            except (OSError, ValueError):
                pass

    def wait(self, timeout: float) -> None:
        deadline = time.time() + timeout
        while self.poll() is None:
            if time.time() > deadline:
                raise subprocess.TimeoutExpired(self.pid, timeout)
            time.sleep(0.5)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


def submit(executor, cluster: str, folder: Path, run_ids: list[str]) -> list[SubmittedJob]:
    """Submit these runs as one batch (one job array on SLURM) and record each submission."""
    from ampbench.core.runstore import atomic_write_text

    with executor.batch():
        jobs = [executor.submit(run_submitted, str(folder), run_id) for run_id in run_ids]
    out = []
    for run_id, job in zip(run_ids, jobs):
        run_dir = Path(folder) / run_id
        run_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(
            run_dir / SUBMIT_FILE,
            json.dumps(
                {
                    "cluster": cluster,
                    "job_id": str(job.job_id),
                    "folder": str(Path(job.paths.folder).resolve()),
                    "host": socket.gethostname(),
                    "submitted": time.time(),
                }
            ),
        )
        out.append(SubmittedJob(job, run_dir, cluster))
    return out


def read_submission(run_dir: Path) -> dict:
    return read_json_or_empty(Path(run_dir) / SUBMIT_FILE)


def submission_owner(run_dir: Path, job: dict) -> Optional[str]:
    """The submitted job that holds this run (queued or running), or None.

    A submission whose job already wrote its exit code into study_job.json is over; otherwise
    the local executor's job is alive while its controller process (its job id) is, and a SLURM
    job while squeue/sacct report it in a live state.
    """
    sub = read_submission(run_dir)
    if not sub or (job.get("job_id") == sub.get("job_id") and job.get("exit_code") is not None):
        return None
    if sub.get("cluster") == "local":
        from ampbench.commands.study_exec import _alive

        if sub.get("host") == socket.gethostname() and _alive(int(sub.get("job_id", 0)), ""):
            return f"submitit local job {sub['job_id']}"
        return None
    import submitit

    state = submitit.SlurmJob(sub.get("folder", "."), sub["job_id"]).state
    return f"slurm job {sub['job_id']} ({state})" if state.split(" ")[0] in _LIVE else None


def run_submitted(folder: str, run_id: str) -> int:
    """The submitted function: the run's `python -m ampbench.commands.study_job` process, as a local slot
    starts it (its output in study_job.log), recorded in study_job.json; returns its exit code."""
    from ampbench.core.runlock import proc_start
    from ampbench.commands.study_exec import _write_job

    import submitit

    run_dir = Path(folder) / run_id
    run_dir.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    with open(run_dir / "study_job.log", "ab") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "ampbench.commands.study_job", folder, run_id],
            stdout=out,
            stderr=subprocess.STDOUT,
            env=env,
        )
    # SLURM signals every process of the job; the local executor only this one: pass it on
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda s, f: proc.send_signal(signal.SIGTERM))
    _write_job(
        run_dir,
        host=socket.gethostname(),
        pid=proc.pid,
        proc_start=proc_start(proc.pid),
        started=time.time(),
        exit_code=None,
        job_id=str(submitit.JobEnvironment().job_id),
    )
    code = proc.wait()
    _write_job(run_dir, exit_code=code, ended=time.time())
    return code
