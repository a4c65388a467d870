"""Shared fixtures: a private home for rerun/matplotlib, few threads, tiny CLI runs."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True, scope="session")
def _private_dirs(tmp_path_factory):
    """rerun, matplotlib and warp write settings/caches under the home folder unless told not to."""
    home = tmp_path_factory.mktemp("home")
    for var in ("XDG_CONFIG_HOME", "XDG_DATA_HOME", "XDG_CACHE_HOME"):
        os.environ[var] = str(home / var.lower())
    os.environ["MPLCONFIGDIR"] = str(home / "mpl")
    os.environ.setdefault("WARP_CACHE_PATH", str(REPO / ".warp_cache"))
    yield


@pytest.fixture(autouse=True, scope="session")
def _threads():
    import torch

    from ampbench.core.threads import cpu_share, share_cores

    # pytest-xdist workers share the cores like runs side by side: each gets its share (at most 2
    # threads), and so do the `ampbench` processes it starts (a lone CPU run would take two)
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    torch.set_num_threads(cpu_share(workers))
    share_cores(os.environ, workers)
    yield


@pytest.fixture
def one_thread():
    """One intra-op thread: the learning tests' networks are tiny, and on 2 cores threads only contend."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def run_cli(*args: str, cwd: Path, timeout: float = 600, check: bool = True) -> subprocess.CompletedProcess:
    """Run ``ampbench <args>`` as a user would (a fresh process), returning its output."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.run(
        [sys.executable, "-m", "ampbench.commands.cli", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    if check and proc.returncode != 0:
        raise AssertionError(
            f"ampbench {' '.join(args)} exited {proc.returncode}\n"
            f"stdout:\n{proc.stdout[-4000:]}\nstderr:\n{proc.stderr[-4000:]}"
        )
    return proc


def sigkill_after_first_checkpoint(args: list[str], cwd: Path, run: Path) -> None:
    """Start ``ampbench run <args>`` (a fresh process), SIGKILL it a second after ``run``'s first
    checkpoint appeared (so that it has logged past it), and wait for it to die."""
    import signal
    import time

    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "ampbench.commands.cli", "run", *args],
        cwd=cwd,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 300
    while time.time() < deadline and not (run / "checkpoints/last.pt").exists():
        time.sleep(0.2)
    time.sleep(1.0)
    proc.send_signal(signal.SIGKILL)
    proc.wait()


@pytest.fixture
def cli():
    return run_cli


# Tiny but real settings for CLI runs of SAC on Pendulum (seconds on one CPU core).
PENDULUM_SAC = [
    "env=gym",
    "env.id=Pendulum-v1",
    "algo=sac",
    "env.num_envs=2",
    "algo.batch_size=32",
    "algo.warmup_steps=10",
    "algo.updates_per_step=1",
    "algo.actor.hidden=[32,32]",
    "algo.critic.hidden=[32,32]",
    "log.interval=20",
    "log.checkpoint_interval=40",
    "total_env_steps=400",
    "--quiet",
]


@pytest.fixture
def pendulum_sac():
    return list(PENDULUM_SAC)


# The cheap real sweep objective (small SAC on Pendulum, a batch-size choice): sweep tests add
# the trial budget (total_env_steps) they need.
SWEEP_TRIAL = [
    "env.num_envs=1",
    "algo.updates_per_step=1",
    "log.interval=20",
    "algo.warmup_steps=20",
    "algo.actor.hidden=[32,32]",
    "algo.critic.hidden=[32,32]",
    "replay.capacity=10000",
    "sweep.params.algo.batch_size.choices=[32,64]",
]


# Tiny but real settings for CLI runs of AMP+SAC on the Go2 (MuJoCo C, 16 env steps: seconds);
# callers add the terrain, the eval schedule and the experiment name they need.
GO2_TINY_SAC_AMP = [
    "algo=sac_amp",
    "scale=cpu",
    "backend=mujoco",
    "total_env_steps=16",
    "env.num_envs=2",
    "algo.batch_size=16",
    "algo.warmup_steps=2",
    "algo.updates_per_step=1",
    "replay.capacity=1000",
    "algo.actor.hidden=[16,16]",
    "algo.critic.hidden=[16,16]",
    "algo.amp.batch_size=16",
    "algo.amp.discriminator.hidden=[16,16]",
    "algo.amp.expert_transitions=500",
    "eval.interval=0",
    "log.interval=4",
    "log.checkpoint_interval=8",
    "--quiet",
]
