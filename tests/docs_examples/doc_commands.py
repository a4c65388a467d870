"""Every `ampbench ...` command in README.md and docs/*.md is run or composed, so none of them rots.

Fenced code blocks (no language, or bash/sh/shell/console) are read line by line; each
`ampbench` command (also after `&&` or `|`) is classified by the block's first-line tag
(`# cpu`, `# gpu`, `# slurm`, `# postgres`, `# text`) and by what it contains:

- cpu: run as a user would (a fresh process in one temporary folder per document, in document
  order) with tiny settings put in place of the doc's sizes; a seed range keeps its first two
  seeds and a sweep its first two trials, on at most two workers;
- gpu / slurm / postgres (or a command with ``scale=full``, ``backend=mjwarp``, ``launcher=slurm``
  without the local executor, a ``postgresql://`` storage): composed, never run -
  ``ampbench.commands.cmd_run.plan`` for `run` (plus the Hydra launcher plugin's config for SLURM),
  the sweep config, search space and trial configs for `sweep`;
- `ampbench dashboard` is never served: its arguments are parsed and its target resolved;
- `# text` blocks are not commands (not checked).

``runs/<...>`` placeholders name folders made by earlier commands of the same document.
"""

from __future__ import annotations

import os
import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path


from tests.conftest import REPO, run_cli

DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
TAGS = ("cpu", "gpu", "slurm", "postgres", "text")
SHELL_LANGS = ("", "bash", "sh", "shell", "console")
_FENCE = re.compile(r"^(`{3,})\s*([\w+-]*)\s*$")
_PLACEHOLDER = re.compile(r"<([^<>]+)>")

# Tiny but real settings, per learner family (keys the doc's command sets are replaced).
TINY_COMMON = [
    "total_env_steps=48",
    "log.interval=8",
    "log.checkpoint_interval=16",
    "algo.actor.hidden=[32,32]",
    "algo.critic.hidden=[32,32]",
    "algo.amp.batch_size=32",
    "algo.amp.discriminator.hidden=[32,32]",
    "algo.amp.expert_transitions=1000",
    "eval.interval=0",
]
TINY_SAC = [
    "env.num_envs=2",
    "algo.batch_size=32",
    "algo.warmup_steps=4",
    "algo.updates_per_step=1",
    "replay.capacity=1000",
]
TINY_PPO = ["env.num_envs=2", "algo.num_steps=8", "algo.amp.policy_buffer_size=1000"]
MAX_SEEDS, MAX_TRIALS, MAX_WORKERS = 2, 2, 2


@dataclass
class Command:
    doc: Path
    line: int
    kind: str  # cpu | gpu | slurm | postgres
    argv: list[str]  # after `ampbench`
    text: str = field(default="")
    env: dict[str, str] = field(default_factory=dict)  # VAR=value words before `ampbench`

    @property
    def sub(self) -> str:
        return self.argv[0] if self.argv else ""

    def __str__(self) -> str:
        return f"{self.doc.name}:{self.line}: ampbench {' '.join(self.argv)}"


def fenced_blocks(text: str) -> list[tuple[int, str, list[str]]]:
    """(line number of the first content line, language, lines) of every fenced block."""
    blocks, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        m = _FENCE.match(lines[i].strip())
        if not m:
            i += 1
            continue
        fence, lang, body, start = m.group(1), m.group(2).lower(), [], i + 2
        i += 1
        while i < len(lines) and not lines[i].strip().startswith(fence):
            body.append(lines[i])
            i += 1
        blocks.append((start, lang, body))
        i += 1
    return blocks


def infer_kind(argv: list[str], tag: str) -> str:
    """The tag, unless the command itself needs a GPU, a SLURM cluster or a database server."""
    joined = " ".join(argv)
    if "postgresql" in joined:
        return "postgres"
    if "launcher=slurm" in argv and "launcher.local_executor=true" not in argv:
        return "slurm"
    if tag == "cpu" and any(a in argv for a in ("scale=full", "backend=mjwarp")) or "device=cuda" in joined:
        return "gpu"
    return tag


def extract(doc: Path) -> list[Command]:
    """The `ampbench` commands of a document's shell blocks."""
    out = []
    for start, lang, body in fenced_blocks(doc.read_text()):
        if lang not in SHELL_LANGS or not body:
            continue
        first = body[0].strip()
        tag = first[1:].strip().split()[0] if first.startswith("#") and first[1:].strip() else "cpu"
        if tag not in TAGS:
            tag = "cpu"
        if tag == "text":
            continue
        for k, raw in enumerate(body):
            line = raw.strip()
            if line.startswith("#") or not re.search(
                r"(^|[\s|&;])(ampbench|python3? docs/examples/\S+\.py)\s", line + " "
            ):
                continue
            # A placeholder such as `runs/<flat experiment>` is one word, spaces and all.
            line = _PLACEHOLDER.sub(lambda m: "<" + m.group(1).replace(" ", "_") + ">", line)
            try:
                tokens = shlex.split(line, comments=True)
            except ValueError as e:  # reported by test_doc_commands as a broken command
                out.append(Command(doc, start + k, "unparsable", ["?"], f"{line!r}: {e}"))
                continue
            for part in _split_pipeline(tokens):
                env = {}
                while part and re.fullmatch(r"[A-Z_][A-Z0-9_]*=.*", part[0]):
                    key, value = part.pop(0).split("=", 1)
                    env[key] = value
                if part and part[0] == "ampbench":
                    out.append(Command(doc, start + k, infer_kind(part[1:], tag), part[1:], line, env))
                elif (
                    len(part) > 1
                    and part[0] in ("python", "python3")
                    and part[1].startswith("docs/examples/")
                ):
                    # an example's script: argv keeps "python" as its sub-command
                    out.append(
                        Command(doc, start + k, infer_kind(part[2:], tag), ["python", *part[1:]], line, env)
                    )
    return out


def _split_pipeline(tokens: list[str]) -> list[list[str]]:
    parts, cur = [], []
    for t in tokens:
        if t in ("&&", "||", "|", ";"):
            parts.append(cur)
            cur = []
        else:
            cur.append(t)
    return parts + [cur]


def with_tiny(argv: list[str], tiny: list[str]) -> list[str]:
    """``argv`` with each tiny ``key=value`` replacing the same key, or appended."""
    out = list(argv)
    for t in tiny:
        key = t.split("=", 1)[0]
        idx = [i for i, a in enumerate(out) if a.split("=", 1)[0].lstrip("+~") == key]
        if idx:
            out[idx[0]] = t
        else:
            out.append(t)
    return out


def with_flags(argv: list[str], flags: dict[str, list[str]]) -> list[str]:
    """``argv`` with each ``--flag values...`` replaced (up to the next flag) or appended."""
    out = list(argv)
    for flag, values in flags.items():
        if flag in out:
            i = out.index(flag)
            j = i + 1
            while j < len(out) and not out[j].startswith("--"):
                j += 1
            out[i + 1 : j] = values
        else:
            out += [flag, *values]
    return out


def cap_ranges(argv: list[str]) -> list[str]:
    """seed=A..B -> at most MAX_SEEDS seeds; workers=N -> at most MAX_WORKERS."""
    out = []
    for a in argv:
        m = re.fullmatch(r"seed=(\d+)\.\.(\d+)", a)
        if m:
            lo, hi = int(m[1]), int(m[2])
            a = f"seed={lo}..{min(hi, lo + MAX_SEEDS - 1)}"
        m = re.fullmatch(r"workers=(\d+)", a)
        if m:
            a = f"workers={min(int(m[1]), MAX_WORKERS)}"
        out.append(a)
    return out


def tiny_for(argv: list[str]) -> list[str]:
    algo = next((a.split("=", 1)[1] for a in argv if a.startswith("algo=")), "sac_amp")
    return TINY_COMMON + (TINY_PPO if algo.startswith("ppo") else TINY_SAC)


class Workspace:
    """One temporary folder per document: runs made by earlier commands fill later placeholders."""

    def __init__(self, root: Path) -> None:
        self.root = root

    def experiments(self) -> list[Path]:
        runs = self.root / "runs"
        found = [p for p in runs.iterdir() if p.is_dir() and p.name != "sweeps"] if runs.is_dir() else []
        return sorted(found, key=lambda p: p.stat().st_mtime)

    def resolve(self, argv: list[str]) -> list[str]:
        """Fill ``runs/<...>`` placeholders with experiment folders of this workspace."""
        algo = next((a.split("=", 1)[1] for a in argv if a.startswith("algo=")), None)
        used: list[Path] = []
        out = []
        for a in argv:
            while (m := _PLACEHOLDER.search(a)) is not None:
                words = [
                    w for w in re.split(r"[\W_]+", m.group(1).lower()) if w and w not in ("experiment", "run")
                ]
                exp = self._pick(words, algo, used)
                used.append(exp)
                a = a[: m.start()] + exp.name + a[m.end() :]
            out.append(a)
        return out

    def _pick(self, words: list[str], algo: str | None, used: list[Path]) -> Path:
        exps = [e for e in self.experiments() if e not in used] or self.experiments()
        if not exps:
            raise AssertionError("placeholder with no experiment made by an earlier command of this document")
        words = [w for w in words if w != "other"]

        def score(e: Path) -> tuple[int, int]:
            hit = sum(w in e.name for w in words)
            return hit, int(bool(algo) and e.name.startswith(f"{algo}-"))

        best = max(score(e) for e in exps)
        return [e for e in exps if score(e) == best][-1]


def repo_paths(argv: list[str]) -> list[str]:
    """Paths into docs/examples/ are written relative to the repository root."""
    return [re.sub(r"(^|=|file://)docs/examples/", rf"\g<1>{REPO}/docs/examples/", a) for a in argv]


def run_command(cmd: Command, ws: Workspace) -> None:
    if cmd.kind == "unparsable":
        raise ValueError(f"not a shell command line: {cmd.text}")
    argv = repo_paths(ws.resolve(cmd.argv))
    if cmd.sub == "dashboard":
        return check_dashboard(argv[1:], ws.root)
    if cmd.kind != "cpu":
        return compose_command(cmd.kind, argv, ws.root)
    if cmd.sub == "run":
        argv = with_tiny(cap_ranges(argv), tiny_for(argv)) + ["--quiet"]
    elif cmd.sub == "sweep":
        argv = with_tiny(cap_ranges(argv), [f"sweep.n_trials={MAX_TRIALS}", *tiny_for(argv)])
    elif cmd.sub == "resume":
        argv = argv + ["--quiet"]
    elif cmd.sub == "report" and "--grid-step" not in argv:
        argv = argv + ["--grid-step", "8"]  # tiny runs log every 8 steps; the default grid is 100
    elif argv[:2] == ["bench", "env"]:
        argv = with_flags(
            argv, {"--num-envs": ["2"], "--terrain": ["flat"], "--actions": ["hold"], "--steps": ["5"]}
        )
    elif argv[:2] == ["bench", "train"]:
        argv = with_flags(with_tiny(argv, tiny_for(argv)), {"--seconds": ["2"]})
    elif argv[:2] == ["motions", "build"] and "--out" not in argv:
        argv = argv + ["--out", str(ws.root / "clips")]  # never rewrite the shipped clips
    elif cmd.sub == "python":
        argv = script_argv(argv)
    saved = dict(os.environ)
    os.environ.update({k: repo_paths([v])[0] for k, v in cmd.env.items()})
    try:
        if cmd.sub == "python":
            run_script(argv, ws.root)
        else:
            run_cli(*argv, cwd=ws.root, timeout=300)
    finally:
        os.environ.clear()
        os.environ.update(saved)


def script_argv(argv: list[str]) -> list[str]:
    """An example script's arguments with the tiny settings: Hydra overrides for a training
    script (one taking key=value words), a fine grid for a report script."""
    if any("=" in a and not a.startswith("-") for a in argv[2:]):
        return with_tiny(argv, [*tiny_for(argv), "log.progress=false"])
    if "--out" in argv and "--grid-step" not in argv:
        return argv + ["--grid-step", "8"]
    return argv


def run_script(argv: list[str], cwd: Path) -> None:
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, *argv[1:]],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    if proc.returncode != 0:
        raise AssertionError(
            f"{' '.join(argv)} exited {proc.returncode}\nstdout:\n{proc.stdout[-3000:]}\n"
            f"stderr:\n{proc.stderr[-3000:]}"
        )


def compose_command(kind: str, argv: list[str], cwd: Path) -> None:
    """Check a GPU / SLURM / PostgreSQL command by composing what it would run."""
    sub, rest = argv[0], argv[1:]
    old = os.getcwd()
    os.chdir(cwd)
    try:
        if sub == "run":
            compose_run_command(kind, rest)
        elif sub == "sweep":
            compose_sweep_command(kind, rest)
        else:
            from ampbench.commands.cli import build_parser, parse_command_line

            parse_command_line(build_parser(), argv)  # other commands: valid arguments, as main reads them
    finally:
        os.chdir(old)


def compose_run_command(kind: str, rest: list[str]) -> None:
    from ampbench.commands.cmd_run import plan
    from ampbench.composition.launchers import hydra_launcher_overrides

    if kind == "gpu" and not any(a.startswith("scale=") for a in rest):
        rest = rest + ["scale=full"]  # what a machine with CUDA picks
    # init_from names runs an earlier (not executed) command would have made: compose with it,
    # plan without it (plan checks that the folder exists).
    warm = [a for a in rest if a.startswith("init_from=") and not Path(a.split("=", 1)[1]).exists()]
    p = plan([a for a in rest if a not in warm])
    if warm:
        from ampbench.composition.compose import compose_run

        cfg = compose_run(p.jobs[0] + warm)
        assert cfg.init_from == warm[0].split("=", 1)[1]
    assert p.configs and len(p.configs) == len(p.run_dirs)
    if kind == "gpu":
        assert p.configs[0].scale == "full" or "scale=cpu" in rest
    if kind == "slurm":
        hydra = hydra_launcher_overrides(p.configs[0], len(p.jobs))
        assert hydra[0] == "hydra/launcher=submitit_slurm", hydra
        compose_hydra_launcher(p.jobs[0], hydra)


def compose_hydra_launcher(job: list[str], hydra_overrides: list[str]) -> None:
    """Hydra's own composition of the submitit launcher config (what `--cfg hydra` would print)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from ampbench.composition import schema
    from ampbench.composition.compose import CONFIG_DIR

    schema.register()
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base=None):
            cfg = compose(config_name="config", overrides=job + hydra_overrides, return_hydra_config=True)
    finally:
        GlobalHydra.instance().clear()
    target = cfg.hydra.launcher._target_
    assert target.endswith("SlurmLauncher"), target
    for ov in hydra_overrides[1:]:
        key, value = ov.split("=", 1)
        assert str(cfg.hydra.launcher[key.split(".")[-1]]) == value, (key, value)


def compose_sweep_command(kind: str, rest: list[str]) -> None:
    from ampbench.composition.compose import compose_run
    from ampbench.sweeps.compose import compose_sweep, split_tokens
    from ampbench.sweeps.space import parse_space
    from ampbench.sweeps.trial import validate_space

    req = split_tokens(rest)
    cfg = compose_sweep(req)
    if kind == "postgres":
        assert (cfg.storage or "").startswith("postgresql"), cfg.storage
    space = parse_space(cfg.params)
    overrides = list(cfg.overrides) + req.trial_overrides
    if kind == "gpu" and not any(o.startswith("scale=") for o in overrides):
        overrides.append("scale=full")
    validate_space(space, overrides, compose_run)


def check_dashboard(args: list[str], cwd: Path) -> None:
    from ampbench.commands.cli import build_parser
    from ampbench.commands.cmd_dashboard import storage_url

    ns = build_parser().parse_args(["dashboard", *args])
    target = ns.target if "://" in ns.target or ns.target.startswith("journal:") else str(cwd / ns.target)
    assert storage_url(target)
