"""Train the TD3(+AMP) example in-process with ampbench's composition, builders, trainer and run store.

``AMPBENCH_PLUGINS=docs/examples/td3_amp/td3_amp.py ampbench run hydra.searchpath=[...] algo=td3_amp``
does the same from the CLI (docs/extending.md); this script imports the module itself (which
registers its schema and learner) and adds the example's config folder to the overrides:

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
    """Import td3_amp.py (which registers its config schema and learner) as module ``td3_amp``."""
    if "td3_amp" not in sys.modules:
        spec = importlib.util.spec_from_file_location("td3_amp", HERE / "td3_amp.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules["td3_amp"] = mod
        spec.loader.exec_module(mod)
    return sys.modules["td3_amp"]


def overrides_for(args: list[str]) -> list[str]:
    """The user's overrides plus the example's config folder and algo=td3_amp."""
    out = [f"hydra.searchpath=[file://{HERE}]", "algo=td3_amp", *args]
    if not any(a.startswith("experiment=") for a in args):
        out.append(f"experiment=td3_amp-{time.strftime('%Y%m%d-%H%M%S')}")
    return out


def main(args: list[str]) -> int:
    from ampbench.composition.compose import compose_run
    from ampbench.composition.train import train_run

    load_module()
    cfg = compose_run(overrides_for(args))
    run_dir = Path(cfg.runs_dir) / cfg.experiment / f"seed={cfg.seed}"
    row = train_run(cfg, run_dir, overrides=overrides_for(args))
    print(f"{run_dir}: step {row.get('step')}, task_reward {row.get('task_reward')}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
