"""AMP imitation check on the Go2 CPU backend: AMP+PPO's policy holds its style score
well above a frozen copy of itself against the same discriminator training.

Two runs side by side (one core each), same seed: the learning policy and a control whose actor
is frozen (the critic and the discriminator learn in both). A fresh discriminator (D near 0)
scores every transition about 0.75; against the frozen policy it learns to separate within ~20
iterations and the score falls to ~0.13 and stays there. The learning policy, optimising the
style reward alone (task weight 0), keeps its transitions close enough to the clips that D cannot
do so: measured on a 2-core machine (150 s, 166-188 iterations), a mean score after the first 50
iterations of 0.452 against the control's 0.133 (seed 2, the one tested) and 0.466 against
0.116 (seed 1). The check, over 160 iterations (about 170 s there; at most 270 s, so a slower
machine compares what it reached): that gap is at least 0.15, and the control's score fell
below 0.3 (the discriminator does separate what does not imitate).

Why not "the score climbs 0.2 back from its trough": on the Go2 within 5 CPU minutes that rise
depends on float rounding. The same seed rose 0.203 with the gradient penalty taken by autograd's
double backward and 0.095 with the written-out input gradient (equal to 1e-5 per update; the
runs diverge after a few hundred updates). The rise criterion (>= 0.2 within 5 minutes,
seeded) is asserted on a cheap env instead: ``test_ppo.py::test_amp_ppo_imitates_expert_speed``
(point mass, ~10 s).

The initial action std 0.1 is in action units: with the default action box (hip 0.5, thigh 1.5,
calf 1.0 rad per unit) that is 0.05-0.15 rad of PD-target noise.
"""

from __future__ import annotations

import multiprocessing as mp
import time

import pytest
import torch

SEED, WARMUP, ITERATIONS, BUDGET_S, GAP = 2, 50, 160, 270.0, 0.15
OVERRIDES = [
    "algo=ppo_amp",
    "scale=cpu",
    "backend=mujoco",
    "backend.threads=1",
    f"seed={SEED}",
    "algo.min_std=[0.0]",
    "algo.init_std=0.1",
    "algo.entropy_coef=0.0",
    "algo.amp.style_weight=1.0",
    "algo.amp.task_weight=0.0",
    "algo.amp.updates_per_iteration=2",
    "algo.amp.grad_penalty=50",
    "algo.amp.input_noise=0",  # the plain discriminator: the effect must come from the policy alone
]


def style_scores(overrides: list[str], budget_s: float, freeze_policy: bool = False) -> list[float]:
    """Per-iteration style scores of the rollouts: ``ITERATIONS`` of them, or what ``budget_s`` allows."""
    from ampbench.composition.builders import build_run
    from ampbench.composition.compose import compose_run

    learner = build_run(compose_run(overrides)).learner
    if freeze_policy:  # the control: only the critic and the discriminator learn
        for p in learner.actor_net.parameters():
            p.requires_grad_(False)
    scores = []
    start = time.monotonic()
    while len(scores) < ITERATIONS and time.monotonic() - start < budget_s:
        learner.iterate()
        scores.append(learner.metrics.pop()["style_score"])
    return scores


def _run(freeze_policy: bool, results) -> None:
    """One run in its own process, on one thread."""
    torch.set_num_threads(1)
    results.put((freeze_policy, style_scores(OVERRIDES, BUDGET_S, freeze_policy)))


@pytest.mark.slow
def test_amp_ppo_policy_keeps_its_style_score_above_a_frozen_control_on_go2():
    ctx = mp.get_context("spawn")
    results = ctx.Queue()
    procs = [ctx.Process(target=_run, args=(frozen, results)) for frozen in (False, True)]
    for p in procs:
        p.start()
    runs = dict(results.get(timeout=BUDGET_S + 120) for _ in procs)
    for p in procs:
        p.join(timeout=30)
    learning, frozen = runs[False], runs[True]
    n = min(len(learning), len(frozen))
    assert n >= WARMUP + 20, (len(learning), len(frozen))  # enough iterations to compare
    mean_learning = sum(learning[WARMUP:n]) / (n - WARMUP)
    mean_frozen = sum(frozen[WARMUP:n]) / (n - WARMUP)
    print(
        f"AMP+PPO Go2: {n} iterations, mean style score after {WARMUP}: "
        f"learning {mean_learning:.3f}, frozen {mean_frozen:.3f}"
    )
    assert sum(frozen[n - 10 : n]) / 10 < 0.3, frozen[-10:]  # D separates a policy that does not imitate
    assert mean_learning >= mean_frozen + GAP, (mean_learning, mean_frozen)
