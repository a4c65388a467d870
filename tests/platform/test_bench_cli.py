"""`ampbench bench` prints JSON a user can rely on (rates positive, device named)."""

import json
import os

import pytest


def test_bench_env_json_on_cpu(cli, tmp_path):
    proc = cli(
        "bench",
        "env",
        "--num-envs",
        "2",
        "--terrain",
        "flat",
        "--actions",
        "hold",
        "random",
        "--steps",
        "5",
        "--backend",
        "mujoco",
        "--physics-threads",
        "1",
        "--out",
        str(tmp_path / "b.json"),
        cwd=tmp_path,
    )
    result = json.loads(proc.stdout)
    assert result == json.loads((tmp_path / "b.json").read_text())
    assert result["device"] and result["backend"] == "mujoco"
    assert result["compile"] is False and result["torch_threads"] == 1  # bench env's defaults
    assert set(result["load_average_1min"]) == {"before", "after"}
    cases = {
        (r["terrain"], r["num_envs"], r["actions"] if "actions" in r else r.get("kind"))
        for r in result["results"]
    }
    assert len(cases) == 2
    for r in result["results"]:
        rates = [v for k, v in r.items() if k.endswith("_per_s")]
        assert rates and all(v > 0 for v in rates)
        assert r["threads"] == 1  # --physics-threads: the ideal it is held to is one thread's rate
        # the single-thread mj_step baseline of the same worlds and actions, and the printed ratios
        assert r["single_thread_worlds"] == 2 and r["threads"] >= 1 and r["single_thread_steps_per_s"] > 0
        assert r["physics_over_ideal_threads"] == pytest.approx(
            r["physics_steps_per_s"] / (r["threads"] * r["single_thread_steps_per_s"])
        )
        assert r["env_over_physics"] == pytest.approx(r["env_steps_per_s"] / r["physics_steps_per_s"])
    err = [line for line in proc.stderr.splitlines() if line.startswith("bench env:")]
    assert len(err) == 2 and all("env/physics" in line and "physics/(" in line for line in err)


def test_bench_train_json_on_cpu(cli, tmp_path, pendulum_sac):
    args = [a for a in pendulum_sac if a != "--quiet" and not a.startswith(("total_env_steps", "log."))]
    # an override after the options still counts as an override
    out = cli("bench", "train", *args, "--seconds", "2", "--profile", "prof", "seed=3", cwd=tmp_path).stdout
    result = json.loads(out)
    assert result["overrides"][-1] == "seed=3"
    assert result["algo"] == "sac" and result["num_envs"] == 2 and result["device"].startswith("cpu")
    assert result["env_steps_per_s"] > 0 and result["updates_per_s"] > 0
    # the command sets OpenMP's passive waits before torch loads (unless the user set a policy), and
    # the run takes OMP_NUM_THREADS threads where that is set, else two where waits sleep, else one
    policy = os.environ.get("OMP_WAIT_POLICY", "PASSIVE")
    assert result["omp_wait_policy"] == policy
    alone = min(2, os.cpu_count() or 1) if policy.upper() == "PASSIVE" else 1
    assert result["torch_threads"] == int(os.environ.get("OMP_NUM_THREADS", alone))
    prof = result["profile"]
    assert prof["iterations"] == 3 and prof["clock"] == "cpu_ops"
    # the ops' self time fits in the wall time of the profiled iterations
    assert 0 < prof["total_ms_per_iteration"] <= prof["wall_ms_per_iteration"] * 1.05
    shares = [r["share"] for r in prof["top"]]
    assert shares == sorted(shares, reverse=True) and 0 < sum(shares) <= 1 + 1e-9
    assert any("mm" in r["name"] for r in prof["top"])  # the networks' matmuls are there
    assert "Self CPU" in (tmp_path / "prof" / "ops.txt").read_text()
    assert json.loads((tmp_path / "prof" / "trace.json").read_text())["traceEvents"]


def test_bench_unknown_option_is_an_error(cli, tmp_path):
    r = cli("bench", "train", "algo=sac", "--secnds", "2", cwd=tmp_path, check=False)
    assert r.returncode == 2 and "unrecognized arguments: --secnds 2" in r.stderr.strip().splitlines()[-1]


def test_bench_train_bad_profile_iterations(cli, tmp_path, pendulum_sac):
    args = [a for a in pendulum_sac if a != "--quiet" and not a.startswith(("total_env_steps", "log."))]
    r = cli("bench", "train", *args, "--profile", "p", "--profile-iterations", "0", cwd=tmp_path, check=False)
    assert (
        r.returncode != 0
        and "--profile-iterations must be positive, got 0" in r.stderr.strip().splitlines()[-1]
    )


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--num-envs", "0"], "--num-envs"),
        (["--backend", "mjwarp"], "CUDA"),
        (["--torch-threads", "0"], "--torch-threads must be positive, got 0"),
        (["--physics-threads", "-1"], "--physics-threads must be >= 0 (0: one per core), got -1"),
        (["--compile", "--device", "cuda"], "--compile is for the CPU"),
    ],
)
def test_bench_env_bad_input(cli, tmp_path, args, needle):
    import torch

    if needle == "CUDA" and torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    proc = cli("bench", "env", *args, cwd=tmp_path, check=False)
    assert proc.returncode == 2 and needle in proc.stderr


def test_bench_train_go2_reports_physics_under_policy_actions(cli, tmp_path):
    """On the Go2 env the learner's rate comes with the raw physics rate under its own actions."""
    out = cli(
        "bench",
        "train",
        "algo=ppo_amp",
        "scale=cpu",
        "backend=mujoco",
        "backend.threads=1",
        "env.num_envs=4",
        "algo.num_steps=4",
        "algo.epochs=1",
        "algo.minibatches=1",
        "algo.actor.hidden=[16]",
        "algo.critic.hidden=[16]",
        "algo.amp.discriminator.hidden=[16]",
        "algo.amp.expert_transitions=1000",
        "--seconds",
        "2",
        cwd=tmp_path,
    ).stdout
    result = json.loads(out)
    assert result["algo"] == "ppo_amp" and result["num_envs"] == 4
    assert result["physics_steps_per_s_policy_actions"] > 0
    assert set(result["phase_share"]) == {"collect", "update"}  # PPO: rollout vs learning
    assert sum(result["phase_share"].values()) == pytest.approx(1.0) and result["update_ms"] > 0
    assert result["env_steps_over_physics"] == pytest.approx(
        result["env_steps_per_s"] / result["physics_steps_per_s_policy_actions"]
    )
    # where the time goes: the env step split into physics and task code, then policy, replay, updates
    split = result["split_share"]
    assert set(split) == {"physics", "task", "policy", "replay", "update", "other"}
    assert sum(split.values()) == pytest.approx(1.0) and split["physics"] > 0 and split["task"] > 0
    per_it = result["split_s_per_iteration"]
    assert per_it["update"] == pytest.approx(result["phase_s_per_iteration"]["update"])


def test_bench_replay_compares_the_three_samplers_on_cpu(cli, tmp_path):
    out = cli(
        "bench",
        "replay",
        "--capacity",
        "2000",
        "--batch-size",
        "64",
        "--seconds",
        "0.2",
        "--device",
        "cpu",
        cwd=tmp_path,
    )
    result = json.loads(out.stdout)
    rows = result["results"]
    assert [(r["kind"], r["sampler"]) for r in rows] == [
        ("uniform", ""),
        ("prioritized", "torch"),
        ("prioritized", "torchrl"),
    ]
    assert all(r["capacity"] == 2000 and r["batch_size"] == 64 and r["sample_ms"] > 0 for r in rows)
    assert rows[1]["update_priority_ms"] > 0 and "bench replay: prioritized torchrl" in out.stderr


def test_bench_replay_bad_input(cli, tmp_path):
    r = cli("bench", "replay", "--capacity", "0", cwd=tmp_path, check=False)
    assert r.returncode != 0 and "--capacity 0" in r.stderr.strip().splitlines()[-1]


NOISY_BENCH = """
import argparse, os
import ampbench.commands.cmd_bench as B

def noisy(args):
    print("Warp 1.19.0 initialized:")  # Python-level, as warp's banner
    os.write(1, b"Module mujoco_warp._src.smooth load on device 'cuda:0' (cached)\\n")  # C-level
    return {"env_steps_per_s": 1.0}

B._bench_env = noisy
raise SystemExit(B.main(argparse.Namespace(what="env", out=None)))
"""


def test_library_prints_during_a_bench_go_to_stderr_and_stdout_is_only_the_json():
    """On the GPU warp printed a banner and a line per kernel module to stdout, before the JSON."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", NOISY_BENCH], capture_output=True, text=True, check=True)
    result = json.loads(proc.stdout)
    assert result.pop("load_average_1min").keys() == {"before", "after"}
    assert result == {"env_steps_per_s": 1.0}
    assert "Warp 1.19.0 initialized" in proc.stderr and "Module mujoco_warp" in proc.stderr
