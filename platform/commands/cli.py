"""The `ampbench` command: sub-commands from the modules ``ampbench.commands.cmd_<name>``."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# Before torch is imported (its OpenMP runtime reads this once): threads that finish their share of
# a parallel op sleep instead of spinning. Spinning, two threads beside other busy processes made an
# update 20 x slower than one thread; sleeping, two threads stay faster than one even there
# (docs/results.md, CPU), which lets a CPU run use two (composition.builders.torch_threads).
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from ampbench.core.errors import RunFailed, UserError  # noqa: E402

# Order shown in `ampbench --help`. A module that is not there (a feature not built) is skipped.
SUBCOMMANDS = (
    "run",
    "resume",
    "unlock",
    "ls",
    "eval",
    "study",
    "export",
    "sweep",
    "dashboard",
    "report",
    "view",
    "bench",
    "motions",
)


class _PipeSafe:
    """stdout whose reader may go away: once the pipe is closed, further output is dropped."""

    def __init__(self, stream) -> None:
        self._stream, self._closed = getattr(stream, "_stream", stream), False

    def write(self, text: str) -> int:
        if not self._closed:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._closed = True
                _drop_stdout_fd()
        return len(text)

    def flush(self) -> None:
        if not self._closed:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._closed = True
                _drop_stdout_fd()

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _drop_stdout_fd() -> None:
    """Point fd 1 at /dev/null: the interpreter's final flush at exit must not fail either."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.__stdout__.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ampbench",
        description="Experiment management and benchmarking for adversarial imitation learning on "
        "legged robots: AMP+SAC vs AMP+PPO on a Unitree Go2 (MuJoCo / MuJoCo Warp).",
        epilog="Example: ampbench run algo=sac_amp terrain=wave seed=0..4   "
        "(see `ampbench <command> --help` and docs/)",
    )
    sub = parser.add_subparsers(dest="command", metavar="<command>")
    for name in SUBCOMMANDS:
        try:
            mod = importlib.import_module(f"ampbench.commands.cmd_{name}")
        except ModuleNotFoundError as e:
            if e.name == f"ampbench.commands.cmd_{name}":
                continue
            raise
        p = sub.add_parser(
            mod.NAME,
            help=mod.HELP,
            description=getattr(mod, "DESCRIPTION", mod.HELP),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        mod.add_arguments(p)
        p.set_defaults(_main=mod.main)
    return parser


def parse_command_line(parser: argparse.ArgumentParser, argv: list[str] | None) -> argparse.Namespace:
    """parse_args, where overrides may also follow the options (argparse's positional list ends at
    the first option: `bench train algo=x --seconds 5 seed=1` leaves `seed=1` over)."""
    args, extra = parser.parse_known_args(argv)
    if (
        extra
        and isinstance(getattr(args, "overrides", None), list)
        and all("=" in a and not a.startswith("-") for a in extra)
    ):
        args.overrides.extend(extra)
    elif extra:
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    return args


def main(argv: list[str] | None = None) -> int:
    # TorchRL logs INFO lines (e.g. "Initialized LazyTensorStorage") to stdout unless told otherwise;
    # stdout is for results (`bench` prints JSON meant for a pipe), so library chatter goes to stderr.
    # Read once, when torchrl is first imported: set before the sub-commands import anything.
    os.environ.setdefault("TORCHRL_CONSOLE_STREAM", "stderr")
    sys.stdout = _PipeSafe(sys.stdout)  # `ampbench run ... | head` must not kill the training
    parser = build_parser()
    args = parse_command_line(parser, argv)
    # Hydra's launchers see a rewritten argv: keep the user's command for provenance.
    os.environ.setdefault(
        "AMPBENCH_COMMAND", " ".join(["ampbench", *(sys.argv[1:] if argv is None else argv)])
    )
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
