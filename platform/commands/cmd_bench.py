"""`ampbench bench env|train|replay`: throughput benchmarks, printed as JSON with the device name."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
from pathlib import Path

NAME = "bench"
HELP = (
    "benchmarks (JSON): `bench env` physics vs env step rates, `bench train [overrides]` learner rates, "
    "`bench replay` samplers"
)
DESCRIPTION = """Throughput benchmarks; results are printed as JSON (and written with --out).

  ampbench bench env --num-envs 1024 4096 --terrain flat wave
      raw physics (captured graph replays only) vs Go2Env.step under the same actions
      (held default pose, uniform random, reference-clip joint targets); on MuJoCo C also plain
      single-thread mj_step on the same worlds and actions, with env/physics and
      physics/(threads x single-thread) printed
  ampbench bench train algo=sac_amp --seconds 60
      env steps/s, gradient updates/s and phase timings (collect, sample, update) of a learner
      built from the same config as `ampbench run`
  ampbench bench replay --capacity 10000000 --batch-size 16384
      sample and priority-update time per batch: uniform, prioritized on the device (torch tree),
      prioritized with TorchRL's CPU tree"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="what", metavar="{env,train,replay}", required=True)
    e = sub.add_parser("env", help="physics and env step rates of the Go2 env")
    e.add_argument("--num-envs", type=int, nargs="+", default=[256, 1024, 4096])
    e.add_argument("--terrain", nargs="+", default=["flat", "wave"], choices=["flat", "wave"])
    e.add_argument(
        "--actions",
        nargs="+",
        default=["hold", "random", "reference"],
        choices=["hold", "random", "reference"],
    )
    e.add_argument("--steps", type=int, default=100, help="timed control steps per case")
    e.add_argument("--backend", default="auto", choices=["auto", "mujoco", "mjwarp"])
    e.add_argument("--device", default=None, help="cpu | cuda | cuda:N (default: cuda when present)")
    e.add_argument(
        "--compile", action="store_true", help="compile the env's task code ahead of time (backend.compile)"
    )
    e.add_argument(
        "--torch-threads",
        type=int,
        default=1,
        help="torch intra-op threads of the env's task code (default 1; a CPU `ampbench run` takes two "
        "for its updates: run.torch_threads)",
    )
    e.add_argument(
        "--physics-threads",
        type=int,
        default=0,
        help="MuJoCo C rollout threads (backend.threads; default 0: one per core)",
    )
    e.add_argument("--out", type=Path, default=None)
    t = sub.add_parser("train", help="learner throughput under `ampbench run` overrides")
    t.add_argument("overrides", nargs="*")
    t.add_argument("--seconds", type=float, default=30.0, help="timed seconds after warm-up")
    t.add_argument("--out", type=Path, default=None)
    t.add_argument(
        "--profile",
        type=Path,
        default=None,
        metavar="DIR",
        help="after timing, profile --profile-iterations iterations into DIR (ops.txt, trace.json)",
    )
    t.add_argument("--profile-iterations", type=int, default=3)
    r = sub.add_parser(
        "replay", help="uniform vs prioritized (device tree, TorchRL CPU tree) replay sampling"
    )
    r.add_argument("--capacity", type=int, default=1_000_000)
    r.add_argument("--batch-size", type=int, default=16384)
    r.add_argument("--seconds", type=float, default=5.0, help="timed seconds per sampler")
    r.add_argument("--device", default=None, help="cpu | cuda | cuda:N (default: cuda when present)")
    r.add_argument("--out", type=Path, default=None)


def _bench_env(args: argparse.Namespace) -> dict:
    import torch

    from ampbench.envs.backends.base import resolve_backend_name
    from ampbench.envs.bench import bench_env
    from ampbench.envs.config import BackendConfig
    from ampbench.core.errors import UserError

    if any(n <= 0 for n in args.num_envs) or args.steps <= 0:
        raise UserError(f"--num-envs {args.num_envs} and --steps {args.steps} must be positive")
    if args.torch_threads <= 0:
        raise UserError(f"--torch-threads must be positive, got {args.torch_threads}")
    if args.physics_threads < 0:
        raise UserError(f"--physics-threads must be >= 0 (0: one per core), got {args.physics_threads}")
    torch.set_num_threads(args.torch_threads)
    name = resolve_backend_name(BackendConfig(name=args.backend))
    if name == "mjwarp" and not torch.cuda.is_available() and args.device != "cpu":
        raise UserError("--backend mjwarp needs CUDA (or --device cpu for MuJoCo Warp's slow CPU device)")
    device = args.device or ("cuda" if name == "mjwarp" else "cpu")
    if args.compile and device != "cpu":
        raise UserError(f"--compile is for the CPU (CUDA replays the task code as graphs), got {device}")
    return bench_env(
        num_envs=args.num_envs,
        terrains=args.terrain,
        actions=args.actions,
        steps=args.steps,
        backend=BackendConfig(name=name, device=device, compile=args.compile, threads=args.physics_threads),
        device=device,
    ) | {"torch_threads": torch.get_num_threads()}


def _bench_train(args: argparse.Namespace) -> dict:
    import torch

    from ampbench.algorithms.bench import bench_learner, profile_learner
    from ampbench.composition.builders import build_run
    from ampbench.commands.cmd_run import _with_scale
    from ampbench.composition.compose import compose_run
    from ampbench.core.errors import UserError
    from ampbench.core.provenance import device_name

    if args.profile is not None and args.profile_iterations <= 0:
        raise UserError(f"--profile-iterations must be positive, got {args.profile_iterations}")
    cfg = compose_run(_with_scale(list(args.overrides)))
    objs = build_run(cfg)
    result = bench_learner(objs.learner, seconds=args.seconds)
    result.update(_physics_baseline(objs.learner, result["env_steps_per_s"]))
    if args.profile is not None:
        result["profile"] = profile_learner(objs.learner, args.profile_iterations, args.profile)
    return {
        "algo": cfg.algo.name,
        "env": cfg.env.name,
        "num_envs": objs.learner.num_envs,
        "device": device_name(str(objs.device)),
        "overrides": list(args.overrides),
        **result,
        # what the CPU figures depend on beside the machine (composition.builders.torch_threads)
        "torch_threads": torch.get_num_threads(),
        "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
    }


def _bench_replay(args: argparse.Namespace) -> dict:
    import torch

    from ampbench.algorithms.bench import compare_prioritized
    from ampbench.core.errors import UserError

    if args.capacity <= 0 or args.batch_size <= 0 or args.seconds <= 0:
        raise UserError(
            f"--capacity {args.capacity}, --batch-size {args.batch_size} and --seconds "
            f"{args.seconds} must be positive"
        )
    device = args.device or ("cuda" if torch.cuda.is_available() else "cpu")
    rows = compare_prioritized(args.capacity, args.batch_size, device, args.seconds)
    return {"device": rows[0]["device"], "results": rows}


def _physics_baseline(learner, env_steps_per_s: float) -> dict:
    """For the Go2 env: the raw physics rate under the learner's own policy actions, and the ratio."""
    from ampbench.envs.bench import physics_rate_under_policy
    from ampbench.envs.go2_env import Go2Env

    if not isinstance(learner.env, Go2Env):
        return {}
    rate = physics_rate_under_policy(learner.env, learner.policy())
    return {"physics_steps_per_s_policy_actions": rate, "env_steps_over_physics": env_steps_per_s / rate}


@contextlib.contextmanager
def stdout_to_stderr():
    """Everything written to stdout inside goes to stderr, at the file-descriptor level.

    The JSON must be the only thing on stdout, but libraries print there: warp's "Warp initialized"
    banner and one "Module ... load" line per kernel module on the GPU, MuJoCo Warp's overflow
    warnings. Redirecting fd 1 catches their C and Python writes alike.
    """
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def main(args: argparse.Namespace) -> int:
    load_before = os.getloadavg()
    with stdout_to_stderr():
        result = {"env": _bench_env, "train": _bench_train, "replay": _bench_replay}[args.what](args)
    # the 1-minute load average before and after: on a shared machine only ratios within a call compare
    result["load_average_1min"] = {"before": load_before[0], "after": os.getloadavg()[0]}
    text = json.dumps(result, indent=2)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    return 0
