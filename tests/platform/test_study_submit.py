"""`ampbench study ... launcher=slurm`: the study's runs as submitit jobs (here its local executor)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from ampbench.core.errors import UserError
from ampbench.commands.study import build_plan

STUDY = Path("runs/studies/smoke")
LOCAL = ["launcher=slurm", "launcher.local_executor=true", "launcher.timeout_min=30"]


def test_the_launcher_is_execution_not_plan(tmp_path):
    plain = build_plan(["study=smoke"])
    submitted = build_plan(["study=smoke", *LOCAL])
    assert submitted.hash() == plain.hash()  # switching to the cluster keeps the study's folder
    assert submitted.launcher == LOCAL
    assert not any(o.startswith("launcher") for r in submitted.runs for o in r.overrides)
    with pytest.raises(UserError, match="launcher=joblib: a study starts its runs itself"):
        build_plan(["study=smoke", "launcher=joblib"])


def test_a_live_submission_owns_its_run_until_its_exit_code_is_recorded(tmp_path):
    from ampbench.commands.study_exec import _write_job, run_owner
    from ampbench.commands.study_submit import SUBMIT_FILE

    d = tmp_path / "run"
    d.mkdir()
    # the local executor's job id is its controller's pid: this process stands in for a live one
    sub = {"cluster": "local", "job_id": str(os.getpid()), "host": os.uname().nodename, "submitted": 0}
    (d / SUBMIT_FILE).write_text(json.dumps(sub))
    assert run_owner(d) == f"submitit local job {os.getpid()}"  # queued: no study_job.json yet
    _write_job(d, job_id=str(os.getpid()), exit_code=0)
    assert run_owner(d) is None  # that job ended
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (d / SUBMIT_FILE).write_text(json.dumps({**sub, "job_id": str(dead.pid)}))
    assert run_owner(d) is None  # a job whose process is gone


def _meta(tmp_path, run_id):
    return json.loads((tmp_path / STUDY / run_id / "meta.json").read_text())


def _starts(out: str) -> list[str]:
    return [ln.split("start ", 1)[1].split(" ")[0] for ln in out.splitlines() if "] start " in ln]


@pytest.mark.slow
def test_smoke_study_through_submitit_local_executor(cli, tmp_path):
    args = ["study", "study=smoke", "study.seeds=[0]", *LOCAL, "--no-report"]
    out = cli(*args, cwd=tmp_path).stdout
    runs = build_plan(["study=smoke", "study.seeds=[0]"]).runs
    assert sorted(_starts(out)) == sorted(r.id for r in runs)  # every run submitted once
    assert "(local job " in out
    for r in runs:
        d = tmp_path / STUDY / r.id
        meta = _meta(tmp_path, r.id)
        assert meta["status"] == "completed" and (d / "eval.npz").is_file(), r.id
        sub = json.loads((d / "study_submit.json").read_text())
        job = json.loads((d / "study_job.json").read_text())
        assert sub["cluster"] == "local" and job["job_id"] == sub["job_id"] and job["exit_code"] == 0
        assert Path(sub["folder"]).is_dir() and (d / "study_job.log").is_file()
        if r.depends_on:  # submitted only once its own seed's stage-1 run completed
            src = _meta(tmp_path, r.depends_on)
            assert meta["init_from"] == str(STUDY / r.depends_on)
            assert sub["submitted"] >= src["end_time"] and meta["start_time"] >= src["end_time"]
    doc = yaml.safe_load((tmp_path / STUDY / "study.yaml").read_text())
    assert doc["execution"]["launcher"] == LOCAL
    again = cli(*args, cwd=tmp_path).stdout  # continues: nothing left to do
    assert _starts(again) == []
