"""PPO's rollout: the keys it keeps, its preallocated ``[num_envs, num_steps]`` storage, and GAE over it."""

from __future__ import annotations

from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch import no_grad
from torchrl.objectives.value import GAE

from ampbench.algorithms.config import PPOConfig

RAW_ACTION = "raw_action"  # the Gaussian sample the log-prob belongs to; "action" is it clamped to the spec
LOG_PROB = "raw_action_log_prob"
# only what the loss reads, so each minibatch gathers no next-step data
LOSS_KEYS = ("observation", RAW_ACTION, "loc", "scale", LOG_PROB, "advantage", "value_target", "state_value")
_REQUIRED_KEYS = (
    "observation",
    RAW_ACTION,
    "loc",
    "scale",
    LOG_PROB,
    ("next", "observation"),
    ("next", "reward"),
    ("next", "done"),
    ("next", "terminated"),
)
_OPTIONAL_KEYS = (
    ("next", "truncated"),
    ("next", "episode_reward"),
    ("next", "step_count"),
    ("next", "reward_terms"),
    ("next", "tracking_ratio"),
    "amp_obs",
    ("next", "amp_obs"),
)


def make_gae(cfg: PPOConfig, critic: TensorDictModule) -> GAE:
    """GAE that bootstraps through ``truncated`` and stops at ``terminated``.

    TorchRL's GAE cuts the recursion at ``done`` and zeroes the next value only at
    ``terminated``, so a time-limit end keeps V(s_final). ``vectorized=False``: the vectorised
    variant splits trajectories with data-dependent shapes (a host sync); 24 steps loop cheaply.
    """
    gae = GAE(
        gamma=cfg.gamma, lmbda=cfg.gae_lambda, value_network=critic, average_gae=False, vectorized=False
    )
    if hasattr(gae, "_sanitize_next_obs_nan"):
        # TorchRL 0.13+ checks next observations for NaN placeholders (left by compact-observation
        # collectors, which this learner does not use) with a host read per rollout: skipped
        gae._sanitize_next_obs_nan = lambda data, in_keys: data
    return gae


def rollout_keys(td: TensorDictBase, with_amp: bool) -> list:
    """The required keys, then the optional ones step ``td`` has; AMP needs both ``amp_obs`` keys."""
    present = set(td.keys(include_nested=True))
    if with_amp and not {"amp_obs", ("next", "amp_obs")} <= present:
        raise KeyError("AMP needs the env to emit 'amp_obs' and ('next', 'amp_obs')")
    return list(_REQUIRED_KEYS) + [k for k in _OPTIONAL_KEYS if k in present]


def allocate_rollout(td: TensorDictBase, keys: list, num_steps: int) -> TensorDictBase:
    """A ``[num_envs, num_steps]`` tensordict of step ``td``'s ``keys`` (allocated once, then reused)."""
    first = td.select(*keys).clone()
    return first.unsqueeze(1).expand(*first.batch_size, num_steps).clone()


def normalised_advantages(gae: GAE, rollout: TensorDictBase) -> None:
    """GAE over the rollout in place, then whole-batch advantage normalisation (rsl_rl), not per minibatch."""
    with no_grad():
        gae(rollout)
        adv = rollout.get("advantage")
        rollout.set("advantage", (adv - adv.mean()) / (adv.std() + 1e-8))
