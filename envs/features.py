"""The AMP feature layout: which quantities, in which order, in which frame.

Defined once here and used by both the motion library (expert transitions) and the Go2 env
(policy transitions), so that the discriminator sees the same features from both sides.
All quantities are in the robot's base (local) frame except the base height (world z).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ampbench.envs.go2 import robot


@dataclass(frozen=True)
class AMPFeatureLayout:
    """Ordered named blocks of the AMP feature vector of one state s (a pair is [s, s'])."""

    blocks: tuple[tuple[str, int], ...] = (
        ("base_height", 1),  # base z above the terrain below it (m)
        ("base_lin_vel", 3),  # base linear velocity, base frame (m/s)
        ("base_ang_vel", 3),  # base angular velocity, base frame (rad/s)
        ("joint_pos", robot.NUM_JOINTS),  # joint angles (rad), actuator order
        ("joint_vel", robot.NUM_JOINTS),  # joint velocities (rad/s)
        ("foot_pos", 3 * len(robot.LEGS)),  # foot centres relative to the base, base frame (m), FL FR RL RR
    )

    @property
    def dim(self) -> int:
        return sum(n for _, n in self.blocks)

    def slices(self) -> dict[str, slice]:
        out, start = {}, 0
        for name, n in self.blocks:
            out[name] = slice(start, start + n)
            start += n
        return out

    def build(self, **quantities: torch.Tensor) -> torch.Tensor:
        """Concatenate named quantities ([..., n] each; base_height may be [...]) in layout order."""
        missing = [name for name, _ in self.blocks if name not in quantities]
        extra = sorted(set(quantities) - {name for name, _ in self.blocks})
        if missing or extra:
            raise ValueError(f"AMP features: missing {missing}, unknown {extra}")
        # the batch shape comes from a multi-element block, so that a 1-element block given
        # without its trailing axis is recognised even when the batch has one element
        batch = next(quantities[name].shape[:-1] for name, n in self.blocks if n > 1)
        parts = []
        for name, n in self.blocks:
            x = quantities[name]
            if n == 1 and x.shape == batch:
                x = x.unsqueeze(-1)
            if x.shape[-1] != n:
                raise ValueError(f"AMP feature {name!r} has size {x.shape[-1]}, expected {n}")
            parts.append(x)
        return torch.cat(parts, dim=-1)

    def split(self, features: torch.Tensor) -> dict[str, torch.Tensor]:
        """Inverse of :meth:`build`."""
        return {name: features[..., s] for name, s in self.slices().items()}


AMP_LAYOUT = AMPFeatureLayout()
