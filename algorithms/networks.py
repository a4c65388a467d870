"""Networks shared by the learners: MLPs, a running observation normaliser, Gaussian actor heads
with per-dimension std floors, SAC's tanh-Gaussian actor and Q-value networks, warm-start loading."""

from __future__ import annotations

from typing import Any, Sequence

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torch.distributions.utils import _sum_rightmost
from torchrl.modules import ProbabilisticActor, TanhNormal, ValueOperator

from ampbench.algorithms.config import MLPConfig

_ACTIVATIONS = {
    "gelu": nn.GELU,
    "relu": nn.ReLU,
    "elu": nn.ELU,
    "tanh": nn.Tanh,
    "silu": nn.SiLU,
    "leaky_relu": nn.LeakyReLU,
}  # slope 0.01 (torch's default; the author's discriminator)

OBS_KEY = "observation"
NORM_OBS_KEY = "observation_norm"  # what actor and critics read: the normalised observation


def build_mlp(in_dim: int, out_dim: int, cfg: MLPConfig) -> nn.Sequential:
    """Linear -> [LayerNorm] -> activation per hidden size, then a linear output layer."""
    if cfg.activation not in _ACTIVATIONS:
        raise ValueError(f"unknown activation {cfg.activation!r}; choose from {sorted(_ACTIVATIONS)}")
    layers: list[nn.Module] = []
    width = in_dim
    for h in cfg.hidden:
        layers.append(nn.Linear(width, h))
        if cfg.layer_norm:
            layers.append(nn.LayerNorm(h))
        layers.append(_ACTIVATIONS[cfg.activation]())
        width = h
    layers.append(nn.Linear(width, out_dim))
    return nn.Sequential(*layers)


def _activation_grad(act: nn.Module, pre: torch.Tensor, post: torch.Tensor) -> torch.Tensor:
    """d act(pre) / d pre, elementwise, for the activations :func:`build_mlp` builds."""
    if isinstance(act, nn.ReLU):
        return (pre > 0).to(pre.dtype)
    if isinstance(act, nn.LeakyReLU):
        return torch.where(pre > 0, torch.ones_like(pre), torch.full_like(pre, act.negative_slope))
    if isinstance(act, nn.ELU):
        return torch.where(pre > 0, torch.ones_like(pre), post + act.alpha)
    if isinstance(act, nn.Tanh):
        return 1.0 - post.square()
    if isinstance(act, nn.SiLU):
        sig = torch.sigmoid(pre)
        return sig * (1.0 + pre * (1.0 - sig))
    if isinstance(act, nn.GELU) and act.approximate == "none":  # Phi(x) + x phi(x)
        cdf = 0.5 * (1.0 + torch.erf(pre * 0.7071067811865476))
        return cdf + pre * torch.exp(-0.5 * pre.square()) * 0.3989422804014327
    raise NotImplementedError(f"no input gradient for {type(act).__name__}")


def mlp_with_input_grad(mlp: Sequence[nn.Module], x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(f(x), df/dx)``, ``[B]`` and ``[B, in]``, of a scalar-output :func:`build_mlp` net (no LayerNorm).

    ``mlp`` is the network's layers.

    The input gradient written out (the chain rule through Linear and activation layers) rather
    than taken by ``torch.autograd.grad(create_graph=True)``: a gradient penalty built on it needs
    only a first-order backward, which ``torch.compile`` can fuse (AOTAutograd has no double
    backward). Same matrix products as autograd's double backward; tested against it.
    """
    linears = [m for m in mlp if isinstance(m, nn.Linear)]
    acts = [m for m in mlp if not isinstance(m, nn.Linear)]
    if linears[-1].out_features != 1 or len(acts) != len(linears) - 1:
        raise ValueError("mlp_with_input_grad needs Linear/activation pairs and one output (no LayerNorm)")
    h, saved = x, []
    for lin, act in zip(linears[:-1], acts):
        pre = lin(h)
        h = act(pre)
        saved.append((pre, h))
    out = linears[-1](h).squeeze(-1)
    grad = linears[-1].weight.to(h.dtype).expand(h.shape[0], -1)  # d out / d h_last, [B, H]
    for lin, act, (pre, post) in zip(reversed(linears[:-1]), reversed(acts), reversed(saved)):
        grad = (grad * _activation_grad(act, pre, post)) @ lin.weight.to(grad.dtype)
    return out, grad


class RunningNorm(nn.Module):
    """Running mean/variance of the inputs (updated on the device, in place); ``forward`` normalises."""

    def __init__(self, dim: int, min_std: float = 1e-2, clip: float = 10.0) -> None:
        super().__init__()
        self.min_std, self.clip = float(min_std), float(clip)
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("var", torch.ones(dim))
        self.register_buffer("count", torch.zeros(()))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        """Merge a batch ``[..., dim]`` into the statistics (Chan et al. parallel update, no sync)."""
        x = x.reshape(-1, self.mean.shape[0]).float()
        n = float(x.shape[0])  # a Python number: a tensor made here would be a host-to-device copy
        b_mean = x.mean(0)
        b_var = x.var(0, unbiased=False)
        total = self.count + n
        delta = b_mean - self.mean
        new_mean = self.mean + delta * (n / total)
        m2 = self.var * self.count + b_var * n + delta.pow(2) * (self.count * n / total)
        self.mean.copy_(new_mean)
        self.var.copy_(m2 / total)
        self.count.copy_(total)

    @property
    def std(self) -> torch.Tensor:
        return self.var.sqrt().clamp_min(self.min_std)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return ((x - self.mean) / self.std).clamp(-self.clip, self.clip)


class IdentityNorm(nn.Module):
    """Stands in for :class:`RunningNorm` when normalisation is off (same interface)."""

    def update(self, x: torch.Tensor) -> None:
        return None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x


def make_obs_norm(dim: int, enabled: bool, min_std: float = 1e-2) -> nn.Module:
    """A running normaliser, or the identity when ``enabled`` is false."""
    return RunningNorm(dim, min_std) if enabled else IdentityNorm()


def action_std_floor(env: Any, min_std: Sequence[float], act_dim: int) -> torch.Tensor:
    """Per-dim std floor ``min_std[type] * action_joint_range`` (docs: per-dimension action metadata)."""
    device = getattr(env, "device", None) or "cpu"
    ranges = getattr(env, "action_joint_range", None)
    types = getattr(env, "action_joint_type", None)
    ranges = torch.full((act_dim,), 2.0) if ranges is None else torch.as_tensor(ranges, dtype=torch.float32)
    types = (
        torch.zeros(act_dim, dtype=torch.long) if types is None else torch.as_tensor(types, dtype=torch.long)
    )
    table = torch.as_tensor(list(min_std), dtype=torch.float32)
    if table.numel() == 1:
        table = table.expand(int(types.max()) + 1)
    if int(types.max()) >= table.numel():
        raise ValueError(f"min_std has {table.numel()} entries but the env has joint type {int(types.max())}")
    return (table[types.cpu()] * ranges.cpu().float()).to(device)


class GaussianHead(nn.Module):
    """Maps an MLP output to ``(loc, scale)``, ``scale`` in ``[floor, max_std]`` per action dimension."""

    # state_dependent=True (SAC): the network outputs 2 * act_dim values, the second half the std
    # before a softplus. False (PPO): one learned log-std parameter per dimension.

    def __init__(
        self,
        act_dim: int,
        floor: torch.Tensor,
        max_std: float = 1.0,
        state_dependent: bool = True,
        init_std: float = 1.0,
    ) -> None:
        super().__init__()
        self.act_dim, self.state_dependent, self.max_std = act_dim, state_dependent, float(max_std)
        self.register_buffer("floor", torch.as_tensor(floor, dtype=torch.float32).reshape(act_dim))
        if not state_dependent:
            self.log_std = nn.Parameter(torch.full((act_dim,), float(init_std)).log())

    def forward(self, out: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if self.state_dependent:
            loc, raw = out.chunk(2, dim=-1)
            scale = nn.functional.softplus(raw)
        else:
            loc = out
            scale = self.log_std.exp().expand_as(loc)
        # the floor wins over max_std when they conflict: it is the contract with the env
        scale = torch.maximum(scale.clamp_max(self.max_std), self.floor)
        return loc, scale


class GaussianActorNet(nn.Module):
    """MLP + :class:`GaussianHead`: observation -> ``(loc, scale)``."""

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        cfg: MLPConfig,
        floor: torch.Tensor,
        max_std: float = 1.0,
        state_dependent: bool = True,
        init_std: float = 1.0,
    ) -> None:
        super().__init__()
        self.mlp = build_mlp(obs_dim, 2 * act_dim if state_dependent else act_dim, cfg)
        self.head = GaussianHead(act_dim, floor, max_std, state_dependent, init_std)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.head(self.mlp(obs))


class _Concat(nn.Module):
    """Q(s, a): concatenates its inputs before the MLP."""

    def __init__(self, mlp: nn.Module) -> None:
        super().__init__()
        self.mlp = mlp

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.mlp(torch.cat((obs, action), dim=-1))


class ExactScoreTanhNormal(TanhNormal):
    """TorchRL's ``TanhNormal`` scoring its own reparameterised samples by the Normal value that made them.

    Why: TorchRL 0.13 (the one that runs with the GPU machine's torch) scores ``log_prob(rsample())``
    by inverting tanh on the float32 action; once tanh saturates, that inverse lands far from the
    generating value and the log-probability (SAC's entropy term and its gradient) is off by orders
    of magnitude. Measured as the AMP+SAC divergence on the H200 (entropy estimate 2.9e7, critic
    loss 3.7e12 at 2.9 M env steps); TorchRL 0.14 fixes it in ``rsample_and_log_prob``, which
    its SACLoss calls instead (this class then changes nothing). Other values go the usual way.
    """

    def rsample(self, sample_shape: torch.Size | tuple = torch.Size()) -> torch.Tensor:
        chain = [self.base_dist.rsample(torch.Size(sample_shape))]
        for t in self.transforms:
            chain.append(t(chain[-1]))
        self._chain = chain  # the sample and the values that made it
        return chain[-1]

    def log_prob(self, value: torch.Tensor) -> torch.Tensor:
        chain = getattr(self, "_chain", None)
        if chain is None or value is not chain[-1]:
            return super().log_prob(value)
        # the change of variables of TransformedDistribution.log_prob, on the forward values
        event_dim = len(self.event_shape)
        lp = 0.0
        for t, x, y in reversed(list(zip(self.transforms, chain[:-1], chain[1:]))):
            event_dim += t.domain.event_dim - t.codomain.event_dim
            lp = lp - _sum_rightmost(t.log_abs_det_jacobian(x, y), event_dim - t.domain.event_dim)
        return lp + _sum_rightmost(
            self.base_dist.log_prob(chain[0]), event_dim - len(self.base_dist.event_shape)
        )


def make_sac_actor(
    obs_dim: int,
    act_dim: int,
    cfg: MLPConfig,
    floor: torch.Tensor,
    max_std: float,
    low: torch.Tensor,
    high: torch.Tensor,
) -> ProbabilisticActor:
    """Tanh-Gaussian actor reading ``observation_norm``; the std floor acts before the tanh."""
    net = GaussianActorNet(obs_dim, act_dim, cfg, floor, max_std, state_dependent=True)
    module = TensorDictModule(net, in_keys=[NORM_OBS_KEY], out_keys=["loc", "scale"])
    return ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        out_keys=["action"],
        distribution_class=ExactScoreTanhNormal,
        distribution_kwargs={"low": low, "high": high},
        return_log_prob=False,
    )


def make_qvalue(obs_dim: int, act_dim: int, cfg: MLPConfig) -> ValueOperator:
    """Q-value network reading ``observation_norm`` and ``action``, writing ``state_action_value``."""
    return ValueOperator(
        _Concat(build_mlp(obs_dim + act_dim, 1, cfg)),
        in_keys=[NORM_OBS_KEY, "action"],
        out_keys=["state_action_value"],
    )


def norm_module(norm: nn.Module) -> TensorDictModule:
    """``observation`` -> ``observation_norm`` through the (shared) normaliser."""
    return TensorDictModule(norm, in_keys=[OBS_KEY], out_keys=[NORM_OBS_KEY])


def policy_with_norm(norm: nn.Module, actor: TensorDictModule) -> TensorDictSequential:
    """The evaluation policy: raw ``observation`` in, ``action`` out."""
    return TensorDictSequential(norm_module(norm), actor)


@torch.no_grad()
def load_widened(module: nn.Module, state: dict[str, torch.Tensor]) -> None:
    """Load ``state`` into ``module`` whose inputs may be wider than the saved ones (new columns zero)."""
    # A 2-D weight that grew along its input dimension gets the saved columns first and zeros in
    # the new columns (new inputs start with no influence); a 1-D buffer that grew (normaliser
    # mean/var) keeps its fresh values beyond the saved prefix. Other mismatches are errors.
    own = module.state_dict()
    missing = [k for k in own if k not in state]
    if missing:
        raise KeyError(f"warm start: checkpoint lacks {missing[:5]}")
    for key, target in own.items():
        src = state[key].to(target.device, target.dtype)
        if src.shape == target.shape:
            target.copy_(src)
        elif (
            target.dim() == 2
            and src.dim() == 2
            and src.shape[0] == target.shape[0]
            and src.shape[1] < target.shape[1]
        ):
            target.zero_()
            target[:, : src.shape[1]].copy_(src)
        elif target.dim() == 1 and src.dim() == 1 and src.shape[0] < target.shape[0]:
            target[: src.shape[0]].copy_(src)
        else:
            raise ValueError(
                f"warm start: {key} has shape {tuple(src.shape)}, expected {tuple(target.shape)}"
            )
