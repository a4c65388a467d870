"""Value checks of a composed run config, before any folder is written (exit 2, one line).

The typed schema checks keys and types; these check what a type cannot say: sizes that must be
positive, discount factors in (0, 1], known activations, replay kinds, env ids and motion files,
a device this machine has, run names that stay inside ``runs_dir``.
"""

from __future__ import annotations

import importlib
import math
import re
from pathlib import PurePath
from typing import Any

from omegaconf import DictConfig, OmegaConf

from ampbench.core.errors import UserError

# key -> (lowest allowed, lowest included?): checked where the key exists (per algorithm)
_AT_LEAST = {
    "total_env_steps": 1,
    "log.interval": 1,
    "log.checkpoint_interval": 0,
    "eval.interval": 0,
    "eval.episodes": 1,
    "eval.max_steps": 1,
    "seed": 0,
    "env.max_episode_steps": 1,
    "env.num_envs": 1,
    "algo.batch_size": 1,
    "algo.warmup_steps": 0,
    "algo.n_step": 1,
    "algo.collect_steps": 1,
    "algo.num_steps": 1,
    "algo.epochs": 1,
    "algo.minibatches": 1,
    "algo.amp.batch_size": 0,  # 0: the PPO minibatch size
    "algo.amp.expert_transitions": 1,
    "replay.capacity": 1,
    "run.max_jobs": 1,
    "algo.updates_per_step": 0,
}
_POSITIVE = ("algo.actor_lr", "algo.critic_lr", "algo.alpha_lr", "algo.lr", "algo.amp.lr", "run.lock_stale_s")
_UNIT = ("algo.gamma", "algo.tau", "algo.gae_lambda")  # in (0, 1]
_CHOICES = {"replay.kind": ("uniform", "prioritized", "recent"), "init_parts": ("actor", "all")}
_DEVICE = re.compile(r"^(auto|cpu|cuda(:\d+)?)$")
_NAMES = ("experiment", "run_name")


def check_run_config(cfg: DictConfig) -> None:
    """UserError naming the first bad value of a composed run config."""
    for key, low in _AT_LEAST.items():
        v = _get(cfg, key)
        if isinstance(v, (int, float)) and not isinstance(v, bool) and v < low:
            raise UserError(f"{key}={v}: must be >= {low}")
    for key in _POSITIVE:
        v = _get(cfg, key)
        if isinstance(v, (int, float)) and not (v > 0 and math.isfinite(v)):
            raise UserError(f"{key}={v}: must be a positive number")
    for key in _UNIT:
        v = _get(cfg, key)
        if isinstance(v, (int, float)) and not 0 < v <= 1:
            raise UserError(f"{key}={v}: must be in (0, 1]")
    for key, choices in _CHOICES.items():
        v = _get(cfg, key)
        if v is not None and v not in choices:
            raise UserError(f"{key}={v}: choose one of {', '.join(choices)}")
    _check_known_keys(cfg, "")
    _check_networks(cfg.algo, "algo")
    _check_names(cfg)
    _check_device(cfg)
    _check_env(cfg)


def _get(cfg: DictConfig, key: str) -> Any:
    return OmegaConf.select(cfg, key, default=None)


def _check_known_keys(node: Any, prefix: str) -> None:
    """``+algo.x=1`` adds a key no schema has (Hydra lets ``+`` through): nothing would read it."""
    import dataclasses

    if not isinstance(node, DictConfig):
        return
    kind = OmegaConf.get_type(node)
    fields = {f.name for f in dataclasses.fields(kind)} if dataclasses.is_dataclass(kind) else None
    for k in node.keys():
        key = f"{prefix}{k}"
        if fields is not None and k not in fields and key != "hydra":
            raise UserError(
                f"{key}: no such config key in {kind.__name__} (a '+' override adds keys nothing reads)"
            )
        if key != "tags":
            _check_known_keys(node._get_node(k), f"{key}.")


def _check_networks(node: Any, prefix: str) -> None:
    """Every ``hidden`` list of positive sizes, every ``activation`` one the networks know."""
    from ampbench.algorithms.networks import _ACTIVATIONS

    if not isinstance(node, DictConfig):
        return
    for k, v in node.items():
        key = f"{prefix}.{k}"
        if k == "hidden" and (not len(v) or any(int(h) < 1 for h in v)):
            raise UserError(f"{key}={list(v)}: hidden sizes must be positive (at least one layer)")
        elif k == "activation" and v not in _ACTIVATIONS:
            raise UserError(f"{key}={v}: unknown activation; choose one of {', '.join(sorted(_ACTIVATIONS))}")
        else:
            _check_networks(v, key)


def _check_names(cfg: DictConfig) -> None:
    """Run and experiment names are relative paths inside runs_dir (reading elsewhere is fine)."""
    for key in _NAMES:
        v = str(cfg[key] or "")
        p = PurePath(v)
        if p.is_absolute() or ".." in p.parts:
            raise UserError(f"{key}={v}: must be a name inside runs_dir (no absolute path, no '..')")


def _check_device(cfg: DictConfig) -> None:
    import torch

    dev = str(cfg.backend.device)
    if not _DEVICE.match(dev):
        raise UserError(f"backend.device={dev}: choose auto, cpu, cuda or cuda:N")
    if dev.startswith("cuda") and not torch.cuda.is_available():
        raise UserError(f"backend.device={dev}: CUDA is not available on this machine")
    if dev.startswith("cuda:") and int(dev.split(":")[1]) >= torch.cuda.device_count():
        raise UserError(f"backend.device={dev}: this machine has {torch.cuda.device_count()} CUDA device(s)")


def _check_env(cfg: DictConfig) -> None:
    if cfg.env.name == "gym":
        import gymnasium as gym

        if not cfg.env.id:
            raise UserError("env=gym needs env.id (a gymnasium id such as Pendulum-v1)")
        try:
            # "module:Id" registers Id on importing module, as gym.make does it (gym.spec alone does not)
            module, _, env_id = cfg.env.id.rpartition(":")
            if module:
                importlib.import_module(module)
            gym.spec(env_id)
        except Exception as e:  # gymnasium's errors name close ids ("Did you mean ...")
            raise UserError(f"env.id={cfg.env.id}: {str(e).splitlines()[0]}") from None
    elif cfg.env.name == "go2":
        from ampbench.envs.motions.library import clip_path

        for name in cfg.motion.clips:
            path = clip_path(name)
            if not path.is_file():
                raise UserError(f"motion.clips: no motion clip {name!r} ({path} does not exist)")
            try:
                with open(path, "rb") as f:
                    f.read(1)
            except OSError as e:
                raise UserError(f"motion.clips: cannot read {path}: {e.strerror}") from None
