"""The `ampbench` command: sub-commands from the modules ``ampbench.cmd_<name>``."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from ampbench.errors import RunFailed, UserError

# Order shown in `ampbench --help`. A module that is not there (a feature not built) is skipped.
SUBCOMMANDS = ("run", "resume", "unlock", "ls", "eval", "study", "export", "sweep", "dashboard", "report", "view", "bench", "motions")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ampbench",
        description="Experiment management and benchmarking for adversarial imitation learning on "
                    "legged robots: AMP+SAC vs AMP+PPO on a Unitree Go2 (MuJoCo / MuJoCo Warp).",
        epilog="Example: ampbench run algo=sac_amp terrain=wave seed=0..4   "
               "(see `ampbench <command> --help` and docs/)")
    sub = parser.add_subparsers(dest="command", metavar="<command>")
    for name in SUBCOMMANDS:
        try:
            mod = importlib.import_module(f"ampbench.cmd_{name}")
        except ModuleNotFoundError as e:
            if e.name == f"ampbench.cmd_{name}":
                continue
            raise
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=getattr(mod, "DESCRIPTION", mod.HELP),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.add_arguments(p)
        p.set_defaults(_main=mod.main)
    return parser


def main(argv: list[str] | None = None) -> int:
    # TorchRL logs INFO lines (e.g. "Initialized LazyTensorStorage") to stdout unless told otherwise;
    # stdout is for results (`bench` prints JSON meant for a pipe), so library chatter goes to stderr.
    # Read once, when torchrl is first imported: set before the sub-commands import anything.
    os.environ.setdefault("TORCHRL_CONSOLE_STREAM", "stderr")
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    # argparse ends a positional list at the first option: `bench train algo=x --seconds 5 seed=1`
    # leaves `seed=1` over. Overrides after options belong to the command's override list.
    if extra and isinstance(getattr(args, "overrides", None), list) and all(
            "=" in a and not a.startswith("-") for a in extra):
        args.overrides.extend(extra)
    elif extra:
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    # Hydra's launchers see a rewritten argv: keep the user's command for provenance.
    os.environ.setdefault("AMPBENCH_COMMAND", " ".join(["ampbench", *(sys.argv[1:] if argv is None else argv)]))
    if not getattr(args, "_main", None):
        parser.print_help()
        return 2
    try:
        return int(args._main(args) or 0)
    except UserError as e:
        print(f"ampbench: error: {e}", file=sys.stderr)
        return 2
    except RunFailed as e:  # recorded in the run's meta.json; the traceback too, not printed
        print(f"ampbench: run {e.run_dir} failed: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("ampbench: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
