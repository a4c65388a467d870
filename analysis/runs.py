"""Loading run folders (config.yaml, metrics.csv, meta.json) and grouping them by config."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import pandas as pd
import yaml

from ampbench.core.errors import UserError

ABSENT = "<absent>"


@dataclass
class Run:
    """One training run: its folder, resolved config, metrics table and provenance."""

    path: Path
    name: str
    config: dict[str, Any]
    flat: dict[str, Any]
    metrics: pd.DataFrame
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def seed(self) -> Any:
        """The run's seed from its config (None when the config has none)."""
        for key, value in self.flat.items():
            if key.split(".")[-1] == "seed":
                return value
        return None

    @property
    def eval_path(self) -> Path | None:
        """The run's eval.npz when `ampbench eval` has written one."""
        p = self.path / "eval.npz"
        return p if p.is_file() else None

    def column(self, name: str) -> np.ndarray:
        """A metrics column as float, or a UserError naming the run when it was never logged."""
        if name not in self.metrics.columns:
            raise UserError(
                f"run {self.name}: metric {name!r} is not in its metrics.csv "
                f"(columns: {', '.join(self.metrics.columns)})"
            )
        return self.metrics[name].to_numpy(dtype=float)


@dataclass
class Group:
    """Runs that share every config value except the seed: replicates of one configuration."""

    label: str
    values: dict[str, Any]
    runs: list[Run]


def seed_list(seeds) -> str:
    """'5 seeds (0, 1, 2, 3, 4)', '1 seed (3)'."""
    seeds = sorted({str(s) for s in seeds}, key=lambda s: (len(s), s))
    return f"{len(seeds)} seed{'s' if len(seeds) != 1 else ''} ({', '.join(seeds)})"


def seeds_per_group(groups: list[Group]) -> str:
    """'5 seeds (0, ..., 4) per group', or each group's seeds where they differ (a missing run)."""
    sets = [frozenset(str(r.seed) for r in g.runs) for g in groups]
    if len(set(sets)) <= 1:
        return f"{seed_list(sets[0] if sets else [])} per group"
    return "each group's seeds: " + "; ".join(f"{g.label} {seed_list(s)}" for g, s in zip(groups, sets))


def flatten(tree: Any, prefix: str = "") -> dict[str, Any]:
    """Nested dicts to {"a.b.c": value}; lists become tuples so they compare and hash."""
    if isinstance(tree, dict):
        out: dict[str, Any] = {}
        for key, value in tree.items():
            out.update(flatten(value, f"{prefix}{key}."))
        return out
    if isinstance(tree, list):
        return {prefix[:-1]: tuple(tree)}
    return {prefix[:-1]: tree}


def _read_metrics(path: Path, name: str) -> pd.DataFrame:
    """metrics.csv as a numeric table sorted by step; corrupt content is a UserError naming the run."""
    try:
        df = pd.read_csv(path)
    except pd.errors.EmptyDataError:
        raise UserError(f"run {name}: metrics.csv is empty ({path})") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise UserError(f"run {name}: corrupt metrics.csv ({path}): {str(exc).splitlines()[0]}") from None
    if "step" not in df.columns:
        raise UserError(f"run {name}: metrics.csv has no 'step' column ({path})")
    for col in df.columns:
        try:
            df[col] = pd.to_numeric(df[col], errors="raise")
        except (ValueError, TypeError):
            raise UserError(
                f"run {name}: corrupt metrics.csv ({path}): column {col!r} holds non-numeric values"
            ) from None
    if df["step"].isna().any():
        raise UserError(f"run {name}: corrupt metrics.csv ({path}): a row without 'step'")
    # A resumed run may have logged a step twice; the later row is the one that counts.
    return df.drop_duplicates("step", keep="last").sort_values("step").reset_index(drop=True)


def load_run(path: Path, root: Path | None = None) -> Run:
    """Read one run folder; missing or corrupt files raise a UserError naming the run."""
    path = Path(path)
    # Named as <experiment>/<run> (relative to the experiment folder's parent) for messages.
    base = root.parent if root is not None else path.parent.parent
    try:
        name = path.relative_to(base).as_posix()
    except ValueError:
        name = path.as_posix()
    cfg_path = path / "config.yaml"
    if not cfg_path.is_file():
        raise UserError(f"run {name}: no config.yaml in {path}")
    try:
        config = yaml.safe_load(cfg_path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise UserError(f"run {name}: corrupt config.yaml: {str(exc).splitlines()[0]}") from None
    if not isinstance(config, dict):
        raise UserError(f"run {name}: config.yaml is not a mapping")
    meta: dict[str, Any] = {}
    if (path / "meta.json").is_file():
        try:
            meta = json.loads((path / "meta.json").read_text())
        except json.JSONDecodeError as exc:
            raise UserError(f"run {name}: corrupt meta.json: {exc}") from None
    metrics = _read_metrics(path / "metrics.csv", name)
    return Run(path=path, name=name, config=config, flat=flatten(config), metrics=metrics, meta=meta)


def is_sweep_folder(path: Path) -> bool:
    """A sweep folder holds the sweeps' study (study.db) or its sensitivity output (sensitivity.md)."""
    return any((path / f).is_file() for f in ("sensitivity.md", "study.db", "importances.json"))


def find_run_dirs(folder: Path) -> list[Path]:
    """Run folders (those with a metrics.csv) at or under `folder`, sorted."""
    if (folder / "metrics.csv").is_file():
        return [folder]
    return sorted(p.parent for p in folder.rglob("metrics.csv"))


def load_runs(folders: Iterable[Path | str], progress: bool = False) -> tuple[list[Run], list[Path]]:
    """All runs under the given experiment folders, and the sweep folders among them."""
    runs: list[Run] = []
    sweeps: list[Path] = []
    todo: list[tuple[Path, Path]] = []
    for folder in map(Path, folders):
        if not folder.is_dir():
            raise UserError(f"{folder}: not a folder")
        if is_sweep_folder(folder):
            # Each trial of a sweep is its own configuration: the sweep is reported by its
            # sensitivity output, not as one curve per trial.
            sweeps.append(folder)
            continue
        dirs = find_run_dirs(folder)
        if not dirs:
            raise UserError(f"{folder}: no runs (no run folder with a metrics.csv under it)")
        todo.extend((d, folder) for d in dirs)
    items: Iterable[tuple[Path, Path]] = todo
    if progress and len(todo) > 1:
        from rich.progress import track

        items = track(todo, description=f"loading {len(todo)} runs", transient=True)
    for run_dir, root in items:
        runs.append(load_run(run_dir, root if run_dir != root else None))
    return runs, sweeps


def _is_run_specific(value: Any, run: Run) -> bool:
    """A path-like value naming the run's own folder (output dirs) never splits groups."""
    return isinstance(value, str) and (run.path.name in value.replace("\\", "/").split("/"))


def differing_keys(runs: list[Run], ignore: Iterable[str] = ("seed",)) -> list[str]:
    """Config keys whose values differ between runs, except ignored and run-specific ones."""
    ignore = set(ignore)
    keys = sorted(set().union(*(r.flat for r in runs))) if runs else []
    out = []
    for key in keys:
        if key.split(".")[-1] in ignore:
            continue
        vals = [r.flat.get(key, ABSENT) for r in runs]
        if all(_is_run_specific(v, r) for v, r in zip(vals, runs)):
            continue
        if len({repr(v) for v in vals}) > 1:
            out.append(key)
    return out


def label_keys(runs: list[Run], keys: list[str]) -> list[str]:
    """Keys worth naming a group by: those not already implied by a differing `*.name` key.

    SAC and PPO configs differ in dozens of algo.* values; `algo.name` says it all, so any key
    whose value is a function of the `*.name` values is left out of the label (not the table).
    """
    # a study names its arms (tags.arm): the arm's name implies its learner and overrides
    names = ["tags.arm"] if "tags.arm" in keys else [k for k in keys if k.endswith(".name")]
    if not names:
        return keys
    out = list(names)
    for key in keys:
        if key in names:
            continue
        seen: dict[tuple, str] = {}
        for r in runs:
            sig = tuple(repr(r.flat.get(n, ABSENT)) for n in names)
            if seen.setdefault(sig, repr(r.flat.get(key, ABSENT))) != repr(r.flat.get(key, ABSENT)):
                out.append(key)
                break
    return out  # the names first: "sac_amp · algo.lr=0.001"


def _label(values: dict[str, Any], keys: list[str]) -> str:
    """A readable group name: values of `*.name` keys (and a study's arm) alone, others as key=value."""
    parts = [str(values[k]) if k.endswith(".name") or k == "tags.arm" else f"{k}={values[k]}" for k in keys]
    return " · ".join(parts) if parts else "all runs"


def group_runs(runs: list[Run], ignore: Iterable[str] = ("seed",)) -> tuple[list[Group], list[str]]:
    """Runs grouped by the config keys that differ between them; the keys are returned too."""
    if not runs:
        raise UserError("no runs to group")
    keys = differing_keys(runs, ignore)
    buckets: dict[tuple, list[Run]] = {}
    for run in runs:
        sig = tuple(repr(run.flat.get(k, ABSENT)) for k in keys)
        buckets.setdefault(sig, []).append(run)
    shown = label_keys(runs, keys)
    groups = []
    for members in buckets.values():
        values = {k: members[0].flat.get(k, ABSENT) for k in keys}
        members.sort(key=lambda r: (str(r.seed), r.name))
        groups.append(Group(label=_label(values, shown), values=values, runs=members))
    groups.sort(key=lambda g: g.label)
    labels = [g.label for g in groups]
    if len(set(labels)) < len(labels):  # two groups whose names render alike: fall back to key=value
        for g in groups:
            g.label = " · ".join(f"{k}={v}" for k, v in g.values.items())
    return groups, keys
