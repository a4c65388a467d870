"""Train the TD3(+AMP) example with ampbench's composition, builders, trainer and run store.

Until the platform has a learner registration hook (docs/extending.md), ``ampbench run`` cannot
reach a learner defined outside the repository; this script does the wiring in-process:

    python docs/examples/td3_amp/train_td3.py env=gym env.id=Pendulum-v1 algo.amp.enabled=false experiment=td3
    python docs/examples/td3_amp/train_td3.py scale=cpu experiment=td3_go2      # TD3+AMP on the Go2

It trains one run (one seed) into runs/<experiment>/seed=<seed>/, the same folder layout,
metrics and checkpoints as `ampbench run`; `ampbench ls`, `ampbench report` read it.
"""

from __future__ import annotations

import importlib.util
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def load_module():
    """Import td3_amp.py (which registers its config schema) as module ``td3_amp``."""
    if "td3_amp" not in sys.modules:
        spec = importlib.util.spec_from_file_location("td3_amp", HERE / "td3_amp.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules["td3_amp"] = mod
        spec.loader.exec_module(mod)
    return sys.modules["td3_amp"]


def wire(setattr_fn=setattr):
    """Make ampbench's builders build a TD3Learner for ``algo=td3_amp``; returns the module."""
    from ampbench import builders

    mod = load_module()
    mod.register()
    if hasattr(builders, "register_learner"):
        return mod  # register() has used the platform's hook
    original = builders.build_learner

    def build_learner(cfg, env, amp):
        algo = builders.typed(cfg.algo)
        if isinstance(algo, mod.TD3Config):
            return mod.build(env, algo, amp, cfg.seed)
        return original(cfg, env, amp)
    setattr_fn(builders, "build_learner", build_learner)
    return mod


def overrides_for(args: list[str]) -> list[str]:
    """The user's overrides plus the example's config folder and algo=td3_amp."""
    out = [f"hydra.searchpath=[file://{HERE}]", "algo=td3_amp", *args]
    if not any(a.startswith("experiment=") for a in args):
        out.append(f"experiment=td3_amp-{time.strftime('%Y%m%d-%H%M%S')}")
    return out


def main(args: list[str]) -> int:
    from ampbench.compose import compose_run
    from ampbench.train import train_run

    wire()
    cfg = compose_run(overrides_for(args))
    run_dir = Path(cfg.runs_dir) / cfg.experiment / f"seed={cfg.seed}"
    row = train_run(cfg, run_dir, overrides=overrides_for(args))
    print(f"{run_dir}: step {row.get('step')}, task_reward {row.get('task_reward')}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
