"""A discriminator with hand-set weights and its hand-made batches (F = 1), shared by the AMP tests."""

from __future__ import annotations

import torch

from ampbench.algorithms.amp import AMPComponent
from ampbench.algorithms.config import AMPConfig, MLPConfig

# raw s and s' of an expert batch and a policy batch
EXPERT_S = torch.tensor([[3.0], [5.0]])
EXPERT_S_NEXT = torch.tensor([[1.0], [7.0]])
POLICY_S = torch.tensor([[1.0], [-1.0]])
POLICY_S_NEXT = torch.tensor([[3.0], [1.0]])


def hand_discriminator(**cfg) -> AMPComponent:
    """D(s, s') = 0.5 * relu(x + 2 x' + 0.5) - 0.25 with x = (s - 1) / 2 (normaliser mean 1, var 4).

    ``cfg``: AMPConfig fields other than the discriminator's layout (loss, grad_penalty, ...).
    """
    amp = AMPComponent(
        1,
        AMPConfig(discriminator=MLPConfig(hidden=[1], activation="relu"), **cfg),
        lambda n: (EXPERT_S[:n], EXPERT_S_NEXT[:n]),
        "cpu",
    )
    with torch.no_grad():
        amp.trunk[0].weight.copy_(torch.tensor([[1.0, 2.0]]))
        amp.trunk[0].bias.fill_(0.5)
        amp.head.weight.fill_(0.5)
        amp.head.bias.fill_(-0.25)
        amp.normalizer.mean.fill_(1.0)
        amp.normalizer.var.fill_(4.0)
        amp.normalizer.count.fill_(100.0)
    return amp
