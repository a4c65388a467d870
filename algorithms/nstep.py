"""n-step transitions from a batched env, computed in a rolling window on the device.

Every vectorised step pushes one 1-step transition per env; once the window holds ``n`` steps,
each push emits exactly one n-step transition per env, the one that starts ``n - 1`` steps ago.
Fixed shapes (always ``num_envs`` outputs) keep the hot loop free of host syncs: an episode end
inside the window shortens that transition's horizon through a mask instead of a Python branch.

Bootstrapping: the horizon stops at the first ``done`` in the window; ``terminated`` there stops
bootstrapping, ``truncated`` keeps it (the value of the final, pre-reset observation is used,
discounted by ``gamma ** steps_to_next_obs``, which TorchRL's TD(0) estimator reads).
"""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDict

# Per-step fields the window needs (others, such as AMP features, ride along and come out as the
# oldest step's value, or as a whole [N, n, ...] sequence when ``keep_sequence`` names them).
REQUIRED = ("observation", "action", "reward", "done", "terminated", "next_observation")


class NStepWindow:
    """Rolling window of the last ``n`` vectorised steps; :meth:`push` returns n-step transitions."""

    def __init__(
        self,
        n: int,
        gamma: float,
        num_envs: int,
        device: torch.device | str,
        keep_sequence: tuple[str, ...] = (),
    ) -> None:
        if n < 1:
            raise ValueError(f"n_step must be >= 1, got {n}")
        self.n, self.gamma, self.num_envs = int(n), float(gamma), int(num_envs)
        self.device = torch.device(device)
        self.keep_sequence = tuple(keep_sequence)
        self.buf: TensorDict | None = None
        self.ptr = 0  # next write slot; equals the oldest slot once the window is full
        self.count = 0  # pushes so far (host counter)
        self.discount = self.gamma ** torch.arange(self.n, device=self.device, dtype=torch.float32)
        # slot order oldest -> newest for each write pointer, precomputed on the device
        self._orders = [
            torch.tensor([(p + i) % self.n for i in range(self.n)], device=self.device) for p in range(self.n)
        ]

    def push(self, step: TensorDict) -> TensorDict | None:
        """Add a step (batch ``[N]``, :data:`REQUIRED` fields, reward/done ``[N]``); n-step output or None."""
        missing = [k for k in REQUIRED if k not in step.keys()]
        if missing:
            raise KeyError(f"n-step window: step lacks {missing}")
        if self.buf is None:
            self.buf = step.unsqueeze(0).expand(self.n, *step.batch_size).clone().zero_()
        self.buf[self.ptr] = step
        self.ptr = (self.ptr + 1) % self.n
        self.count += 1
        if self.count < self.n:
            return None
        return self._emit(self.buf[self._orders[self.ptr]])

    def _emit(self, w: TensorDict) -> TensorDict:
        """The n-step transition that starts at the oldest step of the ordered window ``w`` [n, N]."""
        n, N = self.n, self.num_envs
        done = w["done"].reshape(n, N).float()
        # alive[i] = 1 while no episode ended before step i of the window
        alive = torch.cat((torch.ones_like(done[:1]), torch.cumprod(1.0 - done[:-1], 0)), 0)
        ret = (self.discount[:, None] * alive * w["reward"].reshape(n, N)).sum(0)
        k = alive.sum(0).long()  # horizon in 1..n
        last = (k - 1).view(1, N)
        next_obs = w["next_observation"]
        next_obs = next_obs.gather(0, last.unsqueeze(-1).expand(1, N, next_obs.shape[-1])).squeeze(0)
        term = w["terminated"].reshape(n, N).gather(0, last).squeeze(0)
        done_last = w["done"].reshape(n, N).gather(0, last).squeeze(0)
        out = TensorDict(
            {
                "observation": w["observation"][0],
                "action": w["action"][0],
                "steps_to_next_obs": k.float().unsqueeze(-1),
                "next": {
                    "observation": next_obs,
                    "reward": ret.unsqueeze(-1),
                    "done": done_last.unsqueeze(-1),
                    "terminated": term.unsqueeze(-1),
                    "truncated": (done_last & ~term).unsqueeze(-1),
                },
            },
            batch_size=[N],
            device=self.device,
        )
        for key in w.keys():
            if key not in REQUIRED:
                out[key] = w[key][0]
        for key in self.keep_sequence:
            out[f"{key}_seq"] = w[key].transpose(0, 1)
        if self.keep_sequence:
            out["alive_seq"] = alive.transpose(0, 1)
        return out

    def state_dict(self) -> dict[str, Any]:
        """Window contents and pointers (plain tensors, loadable with ``weights_only=True``)."""
        buf = None if self.buf is None else {k: v for k, v in self.buf.items()}
        return {"ptr": self.ptr, "count": self.count, "buf": buf}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.ptr, self.count = int(state["ptr"]), int(state["count"])
        buf = state["buf"]
        self.buf = (
            None
            if buf is None
            else TensorDict(
                {k: v.to(self.device) for k, v in buf.items()}, batch_size=[self.n, self.num_envs]
            )
        )


def nstep_return(rewards: torch.Tensor, alive: torch.Tensor, gamma: float) -> torch.Tensor:
    """Discounted sum over the last dim of ``rewards * alive`` (used to recompute AMP rewards at sampling)."""
    discount = gamma ** torch.arange(rewards.shape[-1], device=rewards.device, dtype=rewards.dtype)
    return (rewards * alive * discount).sum(-1)
