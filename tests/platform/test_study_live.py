"""The running study command's live status table (rich.live.Live, redrawn at each poll)."""

import io
import json
import subprocess
import sys

from rich.console import Console

from ampbench.commands.cmd_study import LiveStatus
from ampbench.commands.study import build_plan, write_plan
from ampbench.commands import study_exec


def test_live_table_shows_every_run_and_is_redrawn_from_the_folder(tmp_path):
    plan = build_plan(["study=smoke", f"study.runs_dir={tmp_path}"])
    plan.folder.mkdir(parents=True)
    write_plan(plan)
    out = io.StringIO()
    console = Console(file=out, force_terminal=True, width=250, color_system=None)
    first = plan.runs[0]
    with LiveStatus(plan.folder, console=console) as live:
        live.refresh()
        shown = out.getvalue()
        assert all(r.id in shown for r in plan.runs) and "not started" in shown
        assert "completed" not in shown
        d = plan.run_dir(first)
        d.mkdir(parents=True)
        (d / "meta.json").write_text(json.dumps({"status": "completed"}))
        live.log("start flat/x/seed=0 (pid 1)")
        live.refresh()
    text = out.getvalue()
    assert "completed" in text[len(shown) :]  # the redraw read the run's new status
    assert "start flat/x/seed=0 (pid 1)" in text  # log lines print above the table


def test_scheduler_calls_the_live_hook_at_each_poll(tmp_path, monkeypatch):
    plan = build_plan(["study=smoke", f"study.runs_dir={tmp_path}", "study.poll_s=0.05"])
    first = plan.runs[0]
    started = set()

    def spawn(self, slot, run):  # a short real process instead of a training run
        plan.run_dir(run).mkdir(parents=True, exist_ok=True)
        slot.proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(0.5)"])
        slot.run = run
        started.add(run.id)

    monkeypatch.setattr(study_exec.Scheduler, "_spawn", spawn)
    monkeypatch.setattr(
        study_exec, "run_state", lambda p, r: study_exec.DONE if r.id in started else study_exec.PENDING
    )
    polls = []
    states = study_exec.Scheduler(
        plan, log=lambda s: None, only=[first.id], on_poll=lambda: polls.append(1)
    ).run()
    assert states == {first.id: study_exec.DONE} and started == {first.id}
    assert len(polls) >= 3  # once per poll while the run lived (0.5 s at 0.05 s)
