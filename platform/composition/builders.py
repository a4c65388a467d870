"""The only place where config becomes objects: one builder per config group.

Components receive typed dataclass configs (``OmegaConf.to_object``), never a DictConfig.
Shapes are read from env specs by the learners, never from config.
"""

from __future__ import annotations

import importlib
import os
from dataclasses import dataclass
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf

from ampbench.core.errors import UserError
from ampbench.core.threads import lone_run_threads

# register_learner also by the name plugins import it under here (ampbench.composition.builders)
from ampbench.core.plugins import register_learner, registered_learner  # noqa: F401


def typed(node: Any) -> Any:
    """A config node as its dataclass object."""
    return OmegaConf.to_object(node) if isinstance(node, DictConfig) else node


def resolve_device(cfg: DictConfig) -> torch.device:
    """Device of a run: the backend's choice for the Go2, CPU for gym envs unless asked."""
    want = cfg.backend.device
    if cfg.env.name == "gym":
        return torch.device("cpu" if want == "auto" else want)
    backend = resolve_backend(cfg)
    if want == "auto":
        return torch.device("cuda" if backend == "mjwarp" else "cpu")
    if want.startswith("cuda") and not torch.cuda.is_available():
        raise UserError(f"backend.device={want}: CUDA is not available on this machine")
    return torch.device(want)


def resolve_backend(cfg: DictConfig) -> str:
    """``auto`` picks mjwarp when CUDA is present; mjwarp without CUDA needs backend.device=cpu."""
    from ampbench.envs.backends.base import resolve_backend_name

    try:
        name = resolve_backend_name(typed(cfg.backend))
    except ValueError as e:
        raise UserError(str(e)) from None
    if name == "mjwarp" and not torch.cuda.is_available() and cfg.backend.device != "cpu":
        raise UserError(
            "backend=mjwarp needs CUDA, which this machine lacks "
            "(backend.device=cpu runs MuJoCo Warp's slow CPU device on purpose)"
        )
    return name


def num_envs(cfg: DictConfig) -> int:
    """``env.num_envs``, the one home of the world count (a learner's default comes from
    algo_overrides/<algo>.yaml)."""
    n = cfg.env.num_envs
    if n <= 0:
        raise UserError(f"env.num_envs={n}: must be positive")
    return int(n)


def build_motion_library(cfg: DictConfig, device: torch.device):
    """``motion`` group -> MotionLibrary (Go2 only)."""
    from ampbench.envs.go2 import robot
    from ampbench.envs.motions.library import MotionLibrary

    m = typed(cfg.motion)
    return MotionLibrary.from_names(m.clips, m.weights, device=device, transition_dt=robot.CONTROL_DT)


def build_env(
    cfg: DictConfig, device: torch.device, motion_lib=None, n: int | None = None, seed: int | None = None
):
    """``env`` (+ ``terrain``, ``backend``) group -> TorchRL env emitting episode_reward and step_count."""
    from torchrl.envs import Compose, RewardSum, StepCounter, TransformedEnv

    n = num_envs(cfg) if n is None else n
    seed = cfg.seed if seed is None else seed
    if cfg.env.name == "gym":
        from ampbench.envs.gym_env import make_gym_env

        base = make_gym_env(typed(cfg.env), num_envs=n, device=device, seed=seed)
    elif cfg.env.name == "go2":
        from ampbench.envs.go2_env import Go2Env

        backend = typed(cfg.backend)
        backend.name = resolve_backend(cfg)
        base = Go2Env(
            typed(cfg.env),
            typed(cfg.terrain),
            backend,
            num_envs=n,
            device=device,
            motion_lib=motion_lib,
            seed=seed,
        )
    else:
        raise UserError(f"unknown env {cfg.env.name!r}: choose go2 or gym")
    if cfg.env.name == "go2":
        # Go2Env emits episode_reward and step_count itself: a TransformedEnv would bypass its
        # step_and_maybe_reset (the one without a host-side done.any() per step)
        return base
    if isinstance(base, TransformedEnv):  # e.g. gym envs with their own dtype transforms
        base.append_transform(RewardSum())
        base.append_transform(StepCounter())
        return base
    return TransformedEnv(base, Compose(RewardSum(), StepCounter()))


def build_amp(cfg: DictConfig, env, motion_lib, device: torch.device):
    """``algo.amp`` -> AMPComponent fed by the motion library's preloaded expert pairs."""
    amp_cfg = typed(cfg.algo.amp)
    if not amp_cfg.enabled:
        return None
    if motion_lib is None or "amp_obs" not in env.observation_spec.keys():
        raise UserError(
            f"algo={cfg.algo.name} uses AMP, which needs an env with AMP observations "
            f"(env=go2); got env={cfg.env.name}"
        )
    from ampbench.algorithms.amp import AMPComponent
    from ampbench.envs.features import AMP_LAYOUT
    from ampbench.envs.motions.library import ExpertBuffer

    expert = ExpertBuffer(motion_lib, amp_cfg.expert_transitions, seed=cfg.seed)
    feature_dim = env.observation_spec["amp_obs"].shape[-1]
    blocks = AMP_LAYOUT.slices() if feature_dim == AMP_LAYOUT.dim else None
    return AMPComponent(feature_dim, amp_cfg, expert.sample, device, blocks=blocks)


# the built-in learners' modules: importing one registers its learner (register_learner), as a
# plugin module does; imported here, when a learner is built, so composing never pays for them
BUILTIN_LEARNERS = ("ampbench.algorithms.sac", "ampbench.algorithms.ppo")


def build_learner(cfg: DictConfig, env, amp):
    """``algo`` (+ the groups its learner reads, e.g. SAC's ``replay``) -> the registered learner."""
    for module in BUILTIN_LEARNERS:
        importlib.import_module(module)
    algo = typed(cfg.algo)
    entry = registered_learner(type(algo))
    if entry is None:
        raise UserError(
            f"algo={cfg.algo.name}: no learner for schema {type(algo).__name__} "
            f"(a plugin registers one with ampbench.core.plugins.register_learner)"
        )
    return entry.factory(env, algo, amp, cfg.seed, **{g: typed(cfg[g]) for g in entry.groups})


@dataclass
class RunObjects:
    device: torch.device
    env: Any
    learner: Any
    motion_lib: Any
    amp: Any


def torch_threads(cfg: DictConfig) -> int | None:
    """torch's intra-op threads for a CPU run (``run.torch_threads``); None leaves torch's own setting.

    Auto (0): OMP_NUM_THREADS when set (runs side by side get their share: core.threads), else
    core.threads.lone_run_threads(): two where OpenMP's waiting threads sleep, as under the `ampbench`
    command, else one. On this project's 2-core machine two sleeping threads made the default job
    1.1 x faster (its update 1.0-1.5 x), and beside two busy processes still no slower than one;
    spinning ones made the update 20 x slower there. The default job's metrics are equal on one and
    two threads (docs/results.md, CPU: training).
    """
    n = int(cfg.run.torch_threads)
    if n < 0:
        raise UserError(f"run.torch_threads must be >= 0 (0 = auto), got {n}")
    if n > 0:
        return n
    return None if "OMP_NUM_THREADS" in os.environ else lone_run_threads()


def build_run(cfg: DictConfig) -> RunObjects:
    """Everything a training run needs, from the composed config."""
    torch.manual_seed(cfg.seed)
    device = resolve_device(cfg)
    threads = torch_threads(cfg) if device.type == "cpu" else None
    if threads is not None:
        torch.set_num_threads(threads)
    motion_lib = build_motion_library(cfg, device) if cfg.env.name == "go2" else None
    env = build_env(cfg, device, motion_lib)
    amp = build_amp(cfg, env, motion_lib, device)
    learner = build_learner(cfg, env, amp)
    return RunObjects(device, env, learner, motion_lib, amp)
