"""`ampbench study`: the plan (typed, hashed, wired), and study=smoke end to end on the CPU."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from ampbench.core.errors import UserError
from ampbench.core.runstore import read_metrics
from ampbench.commands.study import build_plan
from ampbench.commands.study_exec import read_job

STUDY = Path("runs/studies/smoke")


def test_smoke_plan_wires_stage_two_to_the_same_seed():
    plan = build_plan(["study=smoke"])
    assert [r.id for r in plan.runs][:2] == ["flat/sac_amp/seed=0", "flat/sac_amp/seed=1"]
    assert len(plan.runs) == 8 and plan.folder == STUDY
    wave = plan.by_id()["wave/ppo_amp/seed=1"]
    assert wave.depends_on == "flat/ppo_amp/seed=1"
    assert f"init_from='{STUDY}/flat/ppo_amp/seed=1'" in wave.overrides
    assert "total_env_steps=48" in wave.overrides and "seed=1" in wave.overrides
    assert "experiment=studies/smoke/wave/ppo_amp" in wave.overrides
    assert plan.by_id()["flat/sac_amp/seed=0"].depends_on is None
    # execution settings do not change the plan's hash; what a run computes does
    assert build_plan(["study=smoke", "study.max_parallel=1"]).hash() == plan.hash()
    assert build_plan(["study=smoke", "study.seeds=[0]"]).hash() != plan.hash()
    assert build_plan(["study=smoke", "backend=mujoco"]).hash() != plan.hash()


def test_paper_studies_carry_the_paper_budgets():
    paper = build_plan(["study=paper"])
    assert len(paper.runs) == 20 and paper.cfg.seeds == [0, 1, 2, 3, 4]
    flat, wave = paper.cfg.stages
    assert flat.total_env_steps == 6_000_000_000 and flat.seconds is None
    assert wave.init_from == "flat" and wave.seconds == 48 * 3600
    assert "preset=paper" in paper.runs[0].overrides
    short = build_plan(["study=paper_short"])
    assert "preset=default" in short.runs[0].overrides and short.cfg.runs_per_gpu == 5
    assert all(s.seconds == 360 for s in short.cfg.stages)


@pytest.mark.parametrize(
    "overrides, needle",
    [
        (["study=smoke", "study.seedz=[0]"], "seedz"),
        (["study=smoke", "study.stages.0.nam=x"], "nam"),
        (["study=nosuch"], "study/nosuch"),
        (["algo=sac"], "study=<name>"),
        (["study=smoke", "study.stages.0.init_from=wave"], "not an earlier stage"),
        (["study=smoke", "study.seeds=[1,1]"], "distinct"),
        (["study=smoke", "study.arms.0.control_of=nosuch"], "nosuch"),
    ],
)
def test_bad_study_configs_fail_naming_the_problem(overrides, needle):
    with pytest.raises(UserError, match=needle):
        build_plan(overrides)


def _meta(tmp_path, run_id):
    return json.loads((tmp_path / STUDY / run_id / "meta.json").read_text())


def _starts(out: str) -> list[str]:
    return [ln.split("start ", 1)[1].split(" ")[0] for ln in out.splitlines() if "] start " in ln]


@pytest.mark.slow
def test_smoke_study_end_to_end_rerun_changed_plan_and_retry(cli, tmp_path):
    out = cli("study", "study=smoke", cwd=tmp_path).stdout
    runs = build_plan(["study=smoke"]).runs
    assert sorted(_starts(out)) == sorted(r.id for r in runs)
    for r in runs:
        meta = _meta(tmp_path, r.id)
        assert meta["status"] == "completed" and meta["stopped_by"] == "steps", r.id
        assert (tmp_path / STUDY / r.id / "eval.npz").is_file()
        assert [row["env_steps"] for row in read_metrics(tmp_path / STUDY / r.id / "metrics.csv")][-1] == 48
        if r.depends_on:  # warm-started from its own seed's stage-1 run, after that one ended
            src = _meta(tmp_path, r.depends_on)
            assert meta["init_from"] == str(STUDY / r.depends_on)
            assert meta["start_time"] >= src["end_time"]
    # max_parallel=2: the scheduler had the two first runs of stage 1 alive at once (each started
    # before the other was reaped). Its own records, not the runs' clocks: two-second runs whose
    # processes import torch on a loaded machine need not overlap in their meta.json times.
    a, b = (read_job(tmp_path / STUDY / i) for i in ("flat/sac_amp/seed=0", "flat/sac_amp/seed=1"))
    assert a["started"] < b["ended"] and b["started"] < a["ended"]
    for name in ("flat", "wave"):
        assert (tmp_path / STUDY / "reports" / name / "report.html").is_file()
    doc = yaml.safe_load((tmp_path / STUDY / "study.yaml").read_text())
    assert doc["hash"] == build_plan(["study=smoke"]).hash() and len(doc["runs"]) == 8
    status = cli("study", "status", str(STUDY), cwd=tmp_path).stdout
    assert status.count("completed") == 8 and "wave/ppo_amp/seed=1" in status

    # again: nothing to do
    again = cli("study", "study=smoke", "--no-report", cwd=tmp_path).stdout
    assert _starts(again) == []

    # a changed plan is refused with the diff, nothing written
    before = (tmp_path / STUDY / "study.yaml").read_text()
    proc = cli("study", "study=smoke", "study.stages.1.total_env_steps=64", cwd=tmp_path, check=False)
    assert proc.returncode == 2 and "--force" in proc.stderr and "+    total_env_steps: 64" in proc.stderr
    assert (tmp_path / STUDY / "study.yaml").read_text() == before

    # a failed run is rerun only with --retry-failed, and only it
    failed = tmp_path / STUDY / "wave/ppo_amp/seed=0"
    meta = json.loads((failed / "meta.json").read_text())
    (failed / "meta.json").write_text(json.dumps({**meta, "status": "failed", "error": "simulated"}))
    proc = cli("study", "study=smoke", "--no-report", cwd=tmp_path, check=False)
    assert proc.returncode == 1 and _starts(proc.stdout) == [] and "--retry-failed" in proc.stderr
    out = cli("study", "study=smoke", "--retry-failed", "--no-report", cwd=tmp_path).stdout
    assert _starts(out) == ["wave/ppo_amp/seed=0"]
    assert _meta(tmp_path, "wave/ppo_amp/seed=0")["status"] == "completed"
    assert len(list((tmp_path / STUDY / ".failed").iterdir())) == 1


def _wait_for(predicate, timeout=300.0):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if predicate():
            return True
        time.sleep(0.2)
    return False


@pytest.mark.slow
def test_sigkill_of_the_study_and_of_a_run_then_rerun_completes_each_run_once(cli, tmp_path):
    # stage 1 long enough to be killed in the middle; one seed keeps it short
    args = [
        "study",
        "study=smoke",
        "study.seeds=[0]",
        "study.stages.0.total_env_steps=400",
        "study.stages.0.eval.rollout=false",
        "study.stages.1.eval.rollout=false",
        "--no-report",
    ]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    study = subprocess.Popen(
        [sys.executable, "-m", "ampbench.commands.cli", *args],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    sac = tmp_path / STUDY / "flat/sac_amp/seed=0"
    ppo = tmp_path / STUDY / "flat/ppo_amp/seed=0"
    assert _wait_for(
        lambda: (sac / "checkpoints/last.pt").exists() and (ppo / "checkpoints/last.pt").exists()
    )
    study.send_signal(signal.SIGKILL)
    study.wait()
    ppo_pid = json.loads((ppo / "study_job.json").read_text())["pid"]
    os.kill(ppo_pid, signal.SIGKILL)  # a run killed too: it must be resumed, not started over
    # the SAC run goes on as an orphan: the rerun waits for it rather than starting it again
    out = cli(*args, cwd=tmp_path).stdout
    assert (
        "wait flat/sac_amp/seed=0" in out
        or json.loads((sac / "meta.json").read_text())["status"] == "completed"
    )
    assert "flat/sac_amp/seed=0" not in _starts(out)
    assert "flat/ppo_amp/seed=0" in _starts(out)
    for run_id, every in (("flat/sac_amp/seed=0", 8), ("flat/ppo_amp/seed=0", 8)):
        rows = read_metrics(tmp_path / STUDY / run_id / "metrics.csv")
        assert [r["step"] for r in rows] == [every * k for k in range(1, 200 // every + 1)], run_id
    ppo_meta = _meta(tmp_path, "flat/ppo_amp/seed=0")
    assert ppo_meta["status"] == "completed" and "resumed_at" in ppo_meta
    for arm in ("sac_amp", "ppo_amp"):
        wave, flat = _meta(tmp_path, f"wave/{arm}/seed=0"), _meta(tmp_path, f"flat/{arm}/seed=0")
        assert wave["status"] == "completed" and wave["start_time"] >= flat["end_time"]
        assert [r["step"] for r in read_metrics(tmp_path / STUDY / f"wave/{arm}/seed=0/metrics.csv")] == [
            8,
            16,
            24,
        ]


def test_run_owner_sees_live_processes_only(tmp_path):
    from ampbench.core.runlock import proc_start
    from ampbench.commands.study_exec import PENDING, RUNNING, _write_job, run_owner, run_state

    plan = build_plan(["study=smoke", f"study.runs_dir={tmp_path}"])
    run = plan.runs[0]
    d = plan.run_dir(run)
    d.mkdir(parents=True)
    assert run_owner(d) is None and run_state(plan, run) == PENDING
    _write_job(
        d, host=os.uname().nodename, pid=os.getpid(), proc_start=proc_start(os.getpid()), exit_code=None
    )
    assert run_owner(d) == f"pid {os.getpid()}" and run_state(plan, run) == RUNNING
    _write_job(d, proc_start="1")  # the pid now belongs to another process (pid reuse)
    assert run_owner(d) is None
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    _write_job(d, pid=dead.pid, proc_start="")
    assert run_owner(d) is None
    _write_job(d, exit_code=-9)  # killed by a signal: resumed by the next study command
    assert run_state(plan, run) == PENDING
    _write_job(d, exit_code=2)  # ended badly without writing a status: failed
    assert run_state(plan, run) == "failed"


GiB = 2**30


def test_packing_check_against_the_free_memory_of_each_card():
    from ampbench.commands.study_slots import check_memory

    free = {0: 40 * GiB, 1: 25 * GiB}.__getitem__
    check_memory(2, [0, 1], lambda: (12 * GiB, "a probe"), free, "study.runs_per_gpu")  # 24 GiB fits both
    with pytest.raises(
        UserError,
        match=r"study.runs_per_gpu=3 runs of 10.0 GiB each \(a probe\) need 30.0 GiB, "
        r"GPU 1 has 25.0 GiB free: lower study.runs_per_gpu",
    ):
        check_memory(3, [0, 1], lambda: (10 * GiB, "a probe"), free, "study.runs_per_gpu")
    check_memory(9, [0], lambda: None, free, "k")  # nothing to go by: no check

    def never():
        raise AssertionError("no card: neither a recorded peak nor a probe is asked for")

    check_memory(9, [], never, free, "k")  # the CPU path


def _finished(plan, run, peak):
    d = plan.run_dir(run)
    d.mkdir(parents=True)
    (d / "meta.json").write_text(json.dumps({"status": "completed", "peak_gpu_memory_bytes": peak}))


def test_each_stage_and_arm_goes_by_its_own_recorded_peak_else_a_probe(tmp_path):
    from ampbench.commands.study_slots import study_peak

    probed = []

    def probe(overrides):
        algo = next(o for o in overrides if o.startswith("algo="))
        probed.append((algo, next(o for o in overrides if o.startswith("terrain="))))
        return {"algo=sac_amp": 9 * GiB, "algo=ppo_amp": 3 * GiB}[algo]

    plan = build_plan(["study=smoke", f"study.runs_dir={tmp_path}", "study.runs_per_gpu=3"])
    groups = sorted({(r.stage, r.arm) for r in plan.runs})
    peak, source = study_peak(plan, plan.runs, probe)
    assert (peak, len(probed)) == (9 * GiB, len(groups)) and "probe of" in source and "sac_amp" in source
    probed.clear()
    ppo = [r for r in plan.runs if r.arm == "ppo_amp"]
    assert study_peak(plan, ppo, probe)[0] == 3 * GiB  # --only one arm: its own size, not SAC's
    # a finished run of one (stage, arm) stands for that group only: the other groups are still probed
    first = plan.runs[0]
    _finished(plan, first, 10 * GiB)
    probed.clear()
    peak, source = study_peak(
        plan, [r for r in plan.runs if (r.stage, r.arm) == (first.stage, first.arm)], probe
    )
    assert (peak, probed) == (11 * GiB, [])  # 10 GiB of tensors + 1 GiB context, no probe
    assert source == f"the largest recorded peak of {first.stage}/{first.arm}, with the CUDA context"
    study_peak(plan, plan.runs, probe)
    assert len(probed) == len(groups) - 1
    one = build_plan(["study=smoke", f"study.runs_dir={tmp_path / 'b'}", "study.runs_per_gpu=1"])
    probed.clear()
    assert study_peak(one, one.runs, probe) is None and probed == []  # no packing: no probe


def test_a_run_s_footprint_is_torch_s_reserve_plus_the_cuda_context():
    from ampbench.commands.study_slots import footprint

    # the H100 run of 2026-12-22: 13.7 GiB of tensors at peak, 15.43 GiB reserved, 16.39 GiB in use
    new = {"peak_gpu_memory_bytes": int(13.7 * GiB), "peak_gpu_reserved_bytes": int(15.43 * GiB)}
    assert footprint(new) == int(15.43 * GiB) + GiB
    assert footprint({"peak_gpu_memory_bytes": 2 * GiB}) == 3 * GiB  # older runs: tensors only
    assert footprint({"status": "completed"}) is None  # a CPU run records none
    # five such runs do not fit the H100's 78.7 GiB free, four do (they ran)
    assert 5 * footprint(new) > 78.7 * GiB > 4 * footprint(new)
    # MuJoCo Warp's own pool counts too (torch's counters never see it)
    assert footprint({**new, "peak_physics_gpu_bytes": 4 * GiB}) == footprint(new) + 4 * GiB


def test_a_child_is_pinned_to_the_card_its_parent_sees(monkeypatch):
    from ampbench.commands.study_slots import visible_device

    monkeypatch.delenv("CUDA_VISIBLE_DEVICES", raising=False)
    assert visible_device(1) == "1"
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "4,6")  # the parent's cuda:1 is card 6
    assert (visible_device(0), visible_device(1)) == ("4", "6")


def test_runs_packed_on_the_cpu_get_their_share_of_the_cores(tmp_path, monkeypatch):
    """Each packed CPU run's process gets OMP_NUM_THREADS, its share (core.threads.cpu_share); a lone
    run gets none (it takes two threads itself), and the user's own OMP_NUM_THREADS is kept."""
    import sys

    import torch

    import ampbench.commands.study_slots as X

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    monkeypatch.setattr("os.cpu_count", lambda: 2)
    assert [s.cpu_runs for s in X.slots_for(2, 1, None)] == [2, 2]
    show = [sys.executable, "-c", "import os; print(os.environ.get('OMP_NUM_THREADS'))"]
    out = tmp_path / "out.txt"
    for slot in X.slots_for(2, 1, None)[:1] + X.slots_for(1, 1, None):
        X.start_process(slot, show, out).wait()
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    X.start_process(X.slots_for(2, 1, None)[0], show, out).wait()
    assert out.read_text().split() == ["1", "None", "3"]


def test_cpu_slots_skip_the_memory_check(tmp_path, monkeypatch):
    import torch

    import ampbench.commands.study_slots as X

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    monkeypatch.setattr(X, "probe_peak", lambda *a: pytest.fail("no probe on the CPU"))
    plan = build_plan(["study=smoke", f"study.runs_dir={tmp_path}", "study.runs_per_gpu=4"])
    assert [s.gpu for s in X.make_slots(plan)] == [None, None]  # study=smoke's max_parallel: 2


def test_cuda_slots_k_per_card_after_the_check(tmp_path, monkeypatch):
    import torch

    import ampbench.commands.study_slots as X

    plan = build_plan(
        ["study=smoke", f"study.runs_dir={tmp_path}", "study.runs_per_gpu=2", "study.gpus=[1,3]"]
    )
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(
        X, "probe_peak", lambda overrides, gpu: 5 * GiB if gpu == 1 else pytest.fail("first card")
    )
    monkeypatch.setattr(X, "gpu_free_bytes", lambda g: 11 * GiB)
    assert [s.gpu for s in X.make_slots(plan)] == [1, 1, 3, 3]
    monkeypatch.setattr(X, "gpu_free_bytes", lambda g: 9 * GiB)
    with pytest.raises(UserError, match="GPU 1 has 9.0 GiB free"):
        X.make_slots(plan)
