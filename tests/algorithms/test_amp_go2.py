"""AMP imitation check (issue 10): on the Go2 CPU backend, AMP+PPO raises the policy's style score.

A fresh discriminator (D near 0) scores every transition about 0.75; once it has learned to
separate the motion clips from the policy, the policy's score drops to a trough; imitation is the
policy climbing back out of it against a discriminator that keeps learning. The check: the
10-iteration mean of the rollouts' style score rises at least 0.2 above its trough, seeded,
within a few minutes on 2 cores. Pure style reward (task weight 0), so the rise is imitation.
"""

from __future__ import annotations

import time

import pytest
import torch

OVERRIDES = [
    "algo=ppo_amp", "scale=cpu", "backend=mujoco", "backend.threads=1", "seed=0",
    "algo.min_std=[0.0]", "algo.init_std=0.3", "algo.entropy_coef=0.0",
    "algo.amp.style_weight=1.0", "algo.amp.task_weight=0.0",
    "algo.amp.updates_per_iteration=2", "algo.amp.grad_penalty=50",
]
WINDOW, RISE, BUDGET_S = 10, 0.2, 270.0


def style_rise(overrides: list[str], budget_s: float, freeze_policy: bool = False) -> dict:
    """Train until the windowed style score is RISE above its trough or the budget runs out."""
    from ampbench.builders import build_run
    from ampbench.compose import compose_run

    learner = build_run(compose_run(overrides)).learner
    if freeze_policy:   # control: only the discriminator learns
        for p in learner.actor_net.parameters():
            p.requires_grad_(False)
    scores, sep, trough, best_rise = [], [], (float("inf"), 0.0), 0.0
    start = time.monotonic()
    while time.monotonic() - start < budget_s:
        learner.iterate()
        row = learner.metrics.pop()
        scores.append(row["style_score"])
        sep.append(row["d_expert"] - row["d_policy"])
        if len(scores) < WINDOW:
            continue
        smooth = sum(scores[-WINDOW:]) / WINDOW
        if smooth < trough[0]:
            trough = (smooth, sum(sep[-WINDOW:]) / WINDOW)
        best_rise = max(best_rise, smooth - trough[0])
        if best_rise >= RISE:
            break
    return {"iterations": len(scores), "seconds": round(time.monotonic() - start, 1),
            "trough": round(trough[0], 3), "separation_at_trough": round(trough[1], 3),
            "rise": round(best_rise, 3), "first": round(sum(scores[:WINDOW]) / WINDOW, 3)}



@pytest.mark.slow
def test_amp_ppo_style_score_rises_on_go2(one_thread):
    out = style_rise(OVERRIDES, BUDGET_S)
    print("AMP+PPO Go2 imitation:", out)
    assert out["separation_at_trough"] > 0.5, out    # the discriminator did separate the data
    assert out["trough"] < out["first"] - 0.1, out   # ... and pushed the policy's score down first
    assert out["rise"] >= RISE, out
