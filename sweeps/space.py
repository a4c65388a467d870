"""Search space of a sweep: parsing, validation, sampling into Hydra overrides."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Optional

from ampbench.core.errors import UserError

_KINDS = ("float", "int", "categorical")
_KEYS = {"type", "low", "high", "log", "step", "choices", "times"}


@dataclass(frozen=True)
class Param:
    """One searched value: the config key it sets and how it is drawn."""

    key: str  # Hydra override key, e.g. algo.actor_lr or replay
    kind: str  # float | int | categorical
    low: Optional[float] = None
    high: Optional[float] = None
    log: bool = False
    step: Optional[float] = None
    choices: Optional[tuple] = None
    times: Optional[str] = None  # the drawn value is a ratio: key = value * config[times]

    @property
    def name(self) -> str:
        """The Optuna parameter name (what the dashboard and importances show)."""
        return f"{self.key}/{self.times}" if self.times else self.key

    def extremes(self) -> tuple[Any, Any]:
        """The two ends of the range (first and last choice for a categorical)."""
        if self.kind == "categorical":
            return self.choices[0], self.choices[-1]
        cast = int if self.kind == "int" else float
        return cast(self.low), cast(self.high)

    def grid(self) -> list:
        """Every value the grid sampler visits."""
        if self.kind == "categorical":
            return list(self.choices)
        if self.kind == "int":
            return list(range(int(self.low), int(self.high) + 1, int(self.step or 1)))
        if self.step is None:
            raise UserError(
                f"sweep.params.{self.key}: the grid sampler needs 'step' (or choices) for a float"
            )
        n = int(math.floor((self.high - self.low) / self.step + 1e-9)) + 1
        return [self.low + i * self.step for i in range(n)]

    def suggest(self, trial) -> Any:
        """Draw this parameter from an Optuna trial."""
        if self.kind == "categorical":
            return trial.suggest_categorical(self.name, list(self.choices))
        if self.kind == "int":
            return trial.suggest_int(
                self.name, int(self.low), int(self.high), step=int(self.step or 1), log=self.log
            )
        return trial.suggest_float(self.name, self.low, self.high, step=self.step, log=self.log)


def _number(key: str, spec: dict, field: str) -> float:
    """A required numeric field of a range spec."""
    if field not in spec or spec[field] is None:
        raise UserError(f"sweep.params.{key}: '{field}' is required for type {spec.get('type')}")
    value = spec[field]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise UserError(f"sweep.params.{key}: '{field}' must be a number, got {value!r}")
    return float(value)


def parse_param(key: str, spec: Any) -> Param:
    """Check one search-space entry and turn it into a Param (UserError naming the problem)."""
    if isinstance(spec, (list, tuple)):
        spec = {"type": "categorical", "choices": list(spec)}
    if not isinstance(spec, dict):
        raise UserError(
            f"sweep.params.{key}: expected a mapping (type, low, high...) or a list of choices, got {spec!r}"
        )
    unknown = sorted(set(spec) - _KEYS)
    if unknown:
        raise UserError(
            f"sweep.params.{key}: unknown field(s) {', '.join(unknown)} (allowed: {', '.join(sorted(_KEYS))})"
        )
    kind = spec.get("type", "categorical" if "choices" in spec else "float")
    if kind not in _KINDS:
        raise UserError(f"sweep.params.{key}: type must be one of {', '.join(_KINDS)}, got {kind!r}")
    times = spec.get("times")
    if kind == "categorical":
        choices = spec.get("choices")
        if not isinstance(choices, (list, tuple)) or len(choices) == 0:
            raise UserError(f"sweep.params.{key}: 'choices' must be a non-empty list")
        return Param(key, kind, choices=tuple(choices), times=times)
    low, high = _number(key, spec, "low"), _number(key, spec, "high")
    if not low < high:
        raise UserError(
            f"sweep.params.{key}: empty range [{spec['low']}, {spec['high']}] (low must be < high)"
        )
    log = bool(spec.get("log", False))
    if log and low <= 0:
        raise UserError(f"sweep.params.{key}: a log range needs low > 0, got {spec['low']}")
    step = spec.get("step")
    if step is not None:
        step = _number(key, spec, "step")
        if step <= 0 or step > high - low:
            raise UserError(
                f"sweep.params.{key}: step {spec['step']} must be > 0 "
                f"and fit in [{spec['low']}, {spec['high']}]"
            )
        if log:
            raise UserError(f"sweep.params.{key}: 'step' and 'log' cannot be combined")
    if kind == "int" and any(float(v) != int(v) for v in (low, high) if v is not None):
        raise UserError(f"sweep.params.{key}: an int range needs integer bounds")
    return Param(key, kind, low=low, high=high, log=log, step=step, times=times)


def flatten(params: dict, prefix: str = "") -> list[tuple[str, Any]]:
    """(dotted key, spec) pairs; a mapping without spec fields is a namespace (algo: {amp: {lr: ...}})."""
    out = []
    for k, v in params.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v and not set(v) & _KEYS:
            out += flatten(v, key + ".")
        else:
            out.append((key, v))
    return out


def parse_space(params: dict) -> list[Param]:
    """Parse the whole search space (nested or dotted keys); it must not be empty."""
    pairs = flatten(params or {})
    if not pairs:
        raise UserError("sweep.params is empty: the sweep has nothing to search")
    keys = [k for k, _ in pairs]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise UserError(f"sweep.params: {', '.join(dup)} given twice (nested and dotted)")
    space = [parse_param(key, spec) for key, spec in pairs]
    for p in space:
        if p.times and p.times == p.key:
            raise UserError(f"sweep.params.{p.key}: 'times' cannot refer to the parameter itself")
        if p.times and p.kind == "categorical" and not all(isinstance(c, (int, float)) for c in p.choices):
            raise UserError(f"sweep.params.{p.key}: a ratio ('times') needs numeric choices")
    return space


def to_overrides(space: list[Param], values: dict[str, Any], lookup: Callable[[str], Any]) -> list[str]:
    """Hydra overrides for drawn values; a ratio is multiplied by its reference key's value.

    ``lookup(key)`` returns the value of a config key once the direct overrides are applied,
    so a ratio may refer to a searched key as well as to a fixed one.
    """
    direct = [f"{p.key}={_fmt(values[p.name])}" for p in space if not p.times]
    ratios = []
    for p in space:
        if p.times:
            drawn = {q.key: values[q.name] for q in space if not q.times}
            base = drawn[p.times] if p.times in drawn else lookup(p.times)
            if isinstance(base, bool) or not isinstance(base, (int, float)):
                raise UserError(f"sweep.params.{p.key}: 'times' key {p.times} is not a number ({base!r})")
            ratios.append(f"{p.key}={_fmt(float(values[p.name]) * float(base))}")
    return direct + ratios


def _fmt(value: Any) -> str:
    """A value as Hydra override text (floats keep full precision)."""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)
