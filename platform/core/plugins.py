"""Third-party extensions: modules named in ``AMPBENCH_PLUGINS`` are imported before composing,
and the learner registry that they and the built-in learners register into.

``AMPBENCH_PLUGINS`` holds module names or ``.py`` file paths separated by ``:`` or ``,``. A
plugin registers what it adds (a config schema in Hydra's ConfigStore, a learner factory with
:func:`register_learner`); its yaml options come through ``hydra.searchpath``. Every process
that composes a config (the CLI, Hydra's joblib/submitit jobs, sweep workers) calls
:func:`load_plugins` through ``ampbench.composition.compose``. SAC and PPO register themselves the same way
when their modules are imported (``ampbench.composition.builders.build_learner`` imports them).
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from ampbench.core.errors import UserError

_loaded: set[str] = set()


@dataclass(frozen=True)
class LearnerEntry:
    factory: Callable  # factory(env, algo_cfg, amp, seed, **groups) -> Learner
    groups: tuple[str, ...] = ()  # config groups beside ``algo`` that the learner reads


_LEARNERS: dict[type, LearnerEntry] = {}  # algo schema class -> its learner


def register_learner(schema_cls: type, factory: Callable, groups: tuple[str, ...] = ()) -> None:
    """Make ``build_learner`` call ``factory(env, algo_cfg, amp, seed)`` for ``algo`` configs of class
    ``schema_cls``; each config group named in ``groups`` (SAC: ``replay``) is passed too, by name,
    as its dataclass. A later registration of the same class replaces the earlier one."""
    _LEARNERS[schema_cls] = LearnerEntry(factory, tuple(groups))


def registered_learner(schema_cls: type) -> LearnerEntry | None:
    """The learner registered for ``schema_cls``, or None."""
    return _LEARNERS.get(schema_cls)


def load_plugins() -> None:
    """Import every plugin of ``AMPBENCH_PLUGINS`` once per process."""
    for item in filter(None, (s.strip() for s in re.split(r"[:,]", os.environ.get("AMPBENCH_PLUGINS", "")))):
        if item in _loaded:
            continue
        _import(item)
        _loaded.add(item)


def _import(item: str) -> None:
    if item.endswith(".py"):
        path = Path(item).resolve()
        if not path.exists():
            raise UserError(f"AMPBENCH_PLUGINS: no such file {item}")
        name = f"ampbench_plugin_{path.stem}"
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        return
    try:
        importlib.import_module(item)
    except ModuleNotFoundError as e:
        raise UserError(f"AMPBENCH_PLUGINS: cannot import {item!r}: {e}") from None
