"""Third-party extensions: modules named in ``AMPBENCH_PLUGINS`` are imported before composing.

``AMPBENCH_PLUGINS`` holds module names or ``.py`` file paths separated by ``:`` or ``,``. A
plugin registers what it adds (a config schema in Hydra's ConfigStore, a learner factory with
:func:`ampbench.builders.register_learner`); its yaml options come through ``hydra.searchpath``.
Every process that composes a config (the CLI, Hydra's joblib/submitit jobs, sweep workers)
calls :func:`load_plugins` through ``ampbench.compose``.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import re
import sys
from pathlib import Path

from ampbench.errors import UserError

_loaded: set[str] = set()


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
