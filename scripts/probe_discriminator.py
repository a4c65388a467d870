"""Probe: how a fresh discriminator ranks physically realised Go2 motions against the reference clips.

Collects AMP pairs on the CPU (MuJoCo C) from three controllers, each started from reference
states: ``track`` (PD targets = the clip's next joint angles: near-expert motion), ``stand``
(default pose) and ``random`` (uniform actions). Trains a discriminator (the AMP component of
``algo=sac_amp``, its loss and gradient penalty) on expert vs ``track`` pairs and prints the mean
style score of held-out pairs of each source. A reward that helps imitation ranks
expert > track > stand, random. Used in docs/results.md for the normaliser and penalty choices.

    python scripts/probe_discriminator.py --grad-penalty 1 10 --normalizer both policy --input-noise 0 0.5
"""

from __future__ import annotations

import argparse
import copy

import torch

from ampbench.algorithms.amp import AMPComponent
from ampbench.composition.builders import build_run
from ampbench.composition.compose import compose_run
from ampbench.envs.go2 import robot


def collect(env, mode: str, horizon: int, rounds: int) -> tuple[torch.Tensor, torch.Tensor]:
    """AMP pairs of ``rounds`` x ``horizon`` steps from reference-state resets (fallen worlds dropped)."""
    lib, seen = env.motion_lib, {}
    state_at = lib.state_at

    def recording_state_at(clip, time):  # the reset's clip and phase, to track the clip from there
        seen["clip"], seen["time"] = clip.clone(), time.clone()
        return state_at(clip, time)

    lib.state_at = recording_state_at
    s_all, s_next_all = [], []
    try:
        for _ in range(rounds):
            td = env.reset()
            clip, t0 = seen["clip"], seen["time"]
            alive = torch.ones(env.n, dtype=torch.bool)
            for k in range(horizon):
                if mode == "track":
                    q = state_at(clip, t0 + (k + 1) * robot.CONTROL_DT).joint_pos
                    action = ((q - env.default_pose) / env.action_scale).clamp(-1, 1)
                elif mode == "stand":
                    action = torch.zeros(env.n, robot.NUM_JOINTS)
                else:
                    action = torch.rand(env.n, robot.NUM_JOINTS) * 2 - 1
                td["action"] = action
                out = env.step(td)
                alive &= ~out["next", "done"].reshape(-1)
                if k >= 2:  # skip the first steps after the reset
                    s_all.append(out["amp_obs"][alive])
                    s_next_all.append(out["next", "amp_obs"][alive])
                td = out["next"].clone()
    finally:
        lib.state_at = state_at
    return torch.cat(s_all), torch.cat(s_next_all)


def probe(
    amp_template: AMPComponent,
    data: dict,
    grad_penalty: float,
    normalizer: str,
    steps: int,
    batch: int,
    lr: float,
    input_noise: float = 0.0,
) -> dict[str, float]:
    """Train a fresh discriminator on expert vs ``track``; mean style score of each held-out source."""
    torch.manual_seed(0)
    cfg = copy.deepcopy(amp_template.cfg)
    cfg.grad_penalty, cfg.input_noise = grad_penalty, input_noise
    amp = AMPComponent(amp_template.feature_dim, cfg, amp_template.expert_sampler, "cpu")
    split = {m: (s.shape[0] * 4 // 5) for m, (s, _) in data.items()}
    s_p, s_next_p = (x[: split["track"]] for x in data["track"])
    if normalizer == "both":
        amp.observe_policy(s_p)
    else:
        amp.update_normalizer(s_p)
    opt = torch.optim.AdamW([dict(g, lr=lr) for g in amp.parameter_groups()])
    for _ in range(steps):
        i = torch.randint(s_p.shape[0], (batch,))
        out = amp.loss(s_p[i], s_next_p[i])
        opt.zero_grad()
        (out["loss_amp"] + out["loss_grad"]).backward()
        opt.step()
    scores = {
        m: amp.style_score(s[split[m] :], s_next[split[m] :]).mean().item() for m, (s, s_next) in data.items()
    }
    scores["expert"] = amp.style_score(*amp.sample_expert(5000)).mean().item()
    return scores


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grad-penalty", type=float, nargs="+", default=[0.1, 10.0])
    ap.add_argument("--normalizer", nargs="+", default=["both", "policy"], choices=["both", "policy"])
    ap.add_argument("--input-noise", type=float, nargs="+", default=[0.0])
    ap.add_argument("--hidden", type=int, nargs="+", default=[256, 256])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--num-envs", type=int, default=64)
    args = ap.parse_args()
    run = build_run(
        compose_run(
            [
                "algo=sac_amp",
                "scale=cpu",
                "backend=mujoco",
                "seed=0",
                f"env.num_envs={args.num_envs}",
                f"algo.amp.discriminator.hidden=[{','.join(map(str, args.hidden))}]",
            ]
        )
    )
    env, amp = run.learner.env, run.learner.amp
    torch.manual_seed(0)
    data = {m: collect(env, m, horizon=40, rounds=10) for m in ("track", "stand", "random")}
    print({m: s.shape[0] for m, (s, _) in data.items()}, "pairs")
    for norm in args.normalizer:
        for gp in args.grad_penalty:
            for noise in args.input_noise:
                scores = probe(amp, data, gp, norm, args.steps, batch=1024, lr=1e-3, input_noise=noise)
                print(
                    f"normalizer={norm} grad_penalty={gp} input_noise={noise}: "
                    + " ".join(f"{k}={v:.3f}" for k, v in scores.items()),
                    flush=True,
                )


if __name__ == "__main__":
    main()
