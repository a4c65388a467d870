"""A run's state never lies: locks, signals, restarts, divergence, recorded failures (CLI, tiny CPU runs)."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import torch

from ampbench.core.runstore import RunStore, read_metrics
from tests.conftest import PENDULUM_SAC

TINY = [a for a in PENDULUM_SAC if a != "--quiet"]


def _meta(run):
    return json.loads((run / "meta.json").read_text())


def _ckpt_step(run):
    return torch.load(run / "checkpoints/last.pt", weights_only=True)["trainer"]["step"]


def _wait_for(pred, timeout=120.0):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if pred():
            return
        time.sleep(0.1)
    raise AssertionError("timed out")


def _harness(tmp_path, body: str) -> subprocess.CompletedProcess:
    """Run ``body`` in a fresh Python process inside tmp_path (train_run called from its main thread)."""
    script = tmp_path / "harness.py"
    script.write_text(
        textwrap.dedent(f"""
        import json, os, random, signal, sys, threading
        from pathlib import Path
        from ampbench.composition.compose import compose_run
        from ampbench.core.errors import RunInterrupted
        import ampbench.composition.train as train
        TINY = {TINY!r}
    """)
        + textwrap.dedent(body)
    )
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "OMP_NUM_THREADS": "1"}
    return subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300
    )


def test_twenty_sigterms_at_random_moments_all_end_interrupted(tmp_path):
    """Run 0 gets its SIGTERM inside the build; runs 1-19 at random moments of the build or the loop."""
    proc = _harness(
        tmp_path,
        """
        real_build = train.build_run
        def build_with_signal(cfg):
            if cfg.seed == 0:
                os.kill(os.getpid(), signal.SIGTERM)   # arrives while the run is being built
            return real_build(cfg)
        train.build_run = build_with_signal
        rng, ends = random.Random(25), []
        for seed in range(20):
            cfg = compose_run(TINY + ["experiment=sig", f"seed={seed}", "total_env_steps=100000",
                                      "log.checkpoint_interval=25"])
            timer = threading.Timer(rng.uniform(0.02, 0.6), os.kill, (os.getpid(), signal.SIGTERM))
            if seed:
                timer.start()
            try:
                train.train_run(cfg, Path(f"runs/sig/seed={seed}"), quiet=True)
                ends.append("returned")
            except RunInterrupted as e:
                ends.append(str(e))
            if seed:
                timer.join()
        print(json.dumps(ends))
    """,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    ends = json.loads(proc.stdout.strip().splitlines()[-1])
    assert len(ends) == 20 and all(e.startswith("SIGTERM") for e in ends), ends
    with_ckpt = 0
    for seed in range(20):
        run = tmp_path / f"runs/sig/seed={seed}"
        meta = _meta(run)
        assert meta["status"] == "interrupted" and not (run / "run.lock").exists(), (seed, meta)
        if "at step" in meta["error"]:  # the loop had started: a checkpoint of exactly that step
            step = int(meta["error"].split("at step ")[1])
            assert _ckpt_step(run) == step
            assert all(r["step"] <= step for r in RunStore(run).metrics())
            with_ckpt += 1
        else:
            assert "no checkpoint" in meta["error"] and not (run / "checkpoints/last.pt").exists()
    assert "during the build" in _meta(tmp_path / "runs/sig/seed=0")["error"]
    assert with_ckpt >= 10, ends


def test_a_run_stopped_before_its_first_checkpoint_is_started_over_by_resume(tmp_path, cli):
    proc = _harness(
        tmp_path,
        """
        real_build = train.build_run
        def build_with_signal(cfg):
            os.kill(os.getpid(), signal.SIGTERM)
            return real_build(cfg)
        train.build_run = build_with_signal
        try:
            over = TINY + ["experiment=b", "total_env_steps=80"]
            train.train_run(compose_run(over), Path("runs/b/seed=0"), quiet=True, overrides=over)
        except RunInterrupted as e:
            print(e)
    """,
    )
    assert "SIGTERM during the build" in proc.stdout, proc.stderr[-2000:]
    run = tmp_path / "runs/b/seed=0"
    assert _meta(run)["status"] == "interrupted" and not (run / "checkpoints").exists()
    out = cli("resume", str(run), "--quiet", cwd=tmp_path)
    assert "has no checkpoint (stopped before its first one): starting it over" in out.stdout
    assert _meta(run)["status"] == "completed" and [r["step"] for r in read_metrics(run / "metrics.csv")] == [
        20,
        40,
    ]


def test_a_second_signal_stops_at_once_writing_the_status(tmp_path):
    proc = _harness(
        tmp_path,
        """
        class TwoSignals:
            def on_log(self, step, row):
                if step >= 60:
                    os.kill(os.getpid(), signal.SIGTERM)
                    os.kill(os.getpid(), signal.SIGINT)
        cfg = compose_run(TINY + ["experiment=two", "total_env_steps=100000"])
        train.train_run(cfg, Path("runs/two/seed=0"), callbacks=[TwoSignals()], quiet=True)
    """,
    )
    assert proc.returncode == 128 + signal.SIGINT, proc.stderr[-2000:]
    run = tmp_path / "runs/two/seed=0"
    meta = _meta(run)
    assert meta["status"] == "interrupted" and "SIGTERM then SIGINT: stopped at once" in meta["error"]
    assert not (run / "run.lock").exists()
    assert _ckpt_step(run) == 40  # the periodic one (log.checkpoint_interval=40)


def test_lock_refuses_a_second_writer_then_sigterm_and_resume_lose_no_row(tmp_path, cli):
    args = [a for a in TINY if not a.startswith(("total_env_steps", "log."))]
    args += ["log.interval=10", "log.checkpoint_interval=50", "experiment=lk", "--quiet"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "ampbench.commands.cli", "run", *args, "total_env_steps=1000000"],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    run = tmp_path / "runs/lk/seed=0"
    _wait_for(lambda: (run / "metrics.csv").exists() and len(read_metrics(run / "metrics.csv")) >= 2)
    for second in (["resume", str(run), "--quiet"], ["run", *args, "total_env_steps=1000000", "resume=true"]):
        out = cli(*second, cwd=tmp_path, check=False)
        err = out.stderr.strip().splitlines()
        assert out.returncode == 2 and len(err) == 1, out.stderr
        assert f"pid {proc.pid}" in err[0] and "being written by" in err[0]
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=120) == 130
    assert "SIGTERM: stopping after this iteration" in proc.stderr.read()
    meta, rows = _meta(run), read_metrics(run / "metrics.csv")
    assert meta["status"] == "interrupted" and not (run / "run.lock").exists()
    step = _ckpt_step(run)
    assert rows and all(r["step"] <= step for r in rows)
    # a resume with other overrides is refused with the diff, or accepted and recorded
    end = (step // 10 + 3) * 10  # vectorised steps, a multiple of log.interval
    total = f"total_env_steps={2 * end}"
    out = cli("run", *args, total, "resume=true", cwd=tmp_path, check=False)
    assert out.returncode == 2 and f"total_env_steps: 1000000 -> {2 * end}" in out.stderr
    cli("run", *args, total, "resume=true", "--allow-changes", cwd=tmp_path)  # = run.allow_changes=true
    steps = [r["step"] for r in read_metrics(run / "metrics.csv")]
    assert steps == list(range(10, end + 1, 10))  # none lost, none twice
    meta = _meta(run)
    assert meta["status"] == "completed" and "error" not in meta
    assert meta["override_history"][0]["changes"] == [f"total_env_steps: 1000000 -> {2 * end}"]


def test_unlock_removes_a_dead_owners_lock_and_refuses_a_live_one(tmp_path, cli):
    run = tmp_path / "runs/e/seed=0"
    run.mkdir(parents=True)
    lock = {"host": os.uname().nodename, "pid": os.getpid(), "started": 0, "heartbeat": time.time()}
    (run / "run.lock").write_text(json.dumps(lock))
    out = cli("unlock", str(run), cwd=tmp_path, check=False)
    assert out.returncode == 2 and f"live process {os.getpid()}" in out.stderr
    (run / "run.lock").write_text(json.dumps({**lock, "host": "gone-node", "pid": 99}))
    out = cli("unlock", str(run), cwd=tmp_path)
    assert "held by gone-node pid 99" in out.stdout and not (run / "run.lock").exists()
    assert "is not locked" in cli("unlock", str(run), cwd=tmp_path).stdout


def test_divergence_keeps_the_last_finite_checkpoint(tmp_path, cli):
    """No metric row until the end, a checkpoint every 20 steps: the check runs before each of them.

    Updates start after 40 steps (warm-up), so at least the checkpoint of step 20 is finite."""
    args = [a for a in TINY if not a.startswith(("log.", "algo.warmup_steps"))]
    out = cli(
        "run",
        *args,
        "experiment=dv",
        "log.interval=100000",
        "log.checkpoint_interval=20",
        "algo.warmup_steps=40",
        "algo.actor_lr=1e30",
        "algo.critic_lr=1e30",
        "algo.alpha_lr=1e30",
        "--quiet",
        cwd=tmp_path,
        check=False,
    )
    assert out.returncode == 1 and "seed=0: diverged" in out.stdout, out.stderr
    run = tmp_path / "runs/dv/seed=0"
    meta = _meta(run)
    assert meta["status"] == "diverged" and "holds NaN or inf" in meta["error"]
    diverged_at = int(meta["error"].split("diverged by step ")[1].split(":")[0])
    assert 20 <= _ckpt_step(run) < diverged_at  # the last finite one, never the NaN one
    state = torch.load(run / "checkpoints/last.pt", weights_only=True)["learner"]
    assert all(torch.isfinite(t).all() for t in state["actor"].values() if t.is_floating_point())


def test_failures_after_the_folder_exists_are_recorded_in_one_line(tmp_path, cli):
    short = TINY + ["total_env_steps=80", "--quiet"]
    cli("run", *short, "experiment=src", cwd=tmp_path)
    # warm start from a run of another network size: one line naming the file and the key
    out = cli(
        "run",
        *short,
        "experiment=w",
        "algo.actor.hidden=[16]",
        "init_from=runs/src",
        cwd=tmp_path,
        check=False,
    )
    assert out.returncode == 1 and "Traceback" not in out.stderr
    meta = _meta(tmp_path / "runs/w/seed=0")
    assert meta["status"] == "failed" and "runs/src/seed=0/checkpoints/last.pt does not fit" in meta["error"]
    assert "key 'actor." in meta["error"] and "\n" not in meta["error"]
    # resume with a checkpoint of the wrong structure: status failed, one line, exit 2
    run = tmp_path / "runs/src/seed=0"
    torch.save(
        {"learner": {"other_algo": torch.zeros(3)}, "trainer": {"step": 1}}, run / "checkpoints/last.pt"
    )
    out = cli("resume", str(run), "--quiet", cwd=tmp_path, check=False)
    err = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(err) == 1 and "is missing from the checkpoint" in err[0], out.stderr
    assert _meta(run)["status"] == "failed" and "does not fit" in _meta(run)["error"]
    (run / "checkpoints/last.pt").write_bytes(b"")
    out = cli("resume", str(run), "--quiet", cwd=tmp_path, check=False)
    assert out.returncode == 2 and "the file is empty" in out.stderr and "Traceback" not in out.stderr
