"""Imports only go down: every ampbench module's imports (found with ast, those inside functions
included) follow the layer table below, which is the one source of docs/architecture.md's
"Layers" table (a test checks that the two agree)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# source folder -> import package (pyproject's package-dir)
FOLDERS = {
    "platform": "ampbench",
    "algorithms": "ampbench.algorithms",
    "envs": "ampbench.envs",
    "sweeps": "ampbench.sweeps",
    "analysis": "ampbench.analysis",
}

# platform/'s layers are its sub-folders (``ampbench.<layer>.<module>``); the other folders are
# layers of their own (``ampbench.<folder>.*``). Which layers a layer's modules may import
# (besides the standard library and third-party packages):
PLATFORM_LAYERS = ("commands", "composition", "core")
MAY_IMPORT = {
    "commands": ("commands", "composition", "core", "algorithms", "envs", "sweeps", "analysis"),
    "composition": ("composition", "core", "algorithms", "envs"),
    "algorithms": ("algorithms", "core"),
    "envs": ("envs", "core"),
    "sweeps": ("sweeps", "core"),
    "analysis": ("analysis", "envs", "core"),
    "core": ("core",),
}
LAYERS = (*PLATFORM_LAYERS, *(f for f in FOLDERS if f != "platform"))


def module_files(folders=tuple(FOLDERS)) -> dict[str, Path]:
    """The ampbench modules of these source folders: dotted name -> source file."""
    out = {}
    for folder in folders:
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = list(path.relative_to(ROOT / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([FOLDERS[folder], *parts])] = path
    return out


def layer_of(module: str) -> str | None:
    """The layer of a dotted module name; None for one outside every layer (``ampbench.x``)."""
    parts = module.split(".")
    if len(parts) < 2 or parts[0] != "ampbench":
        return None
    return parts[1] if parts[1] in LAYERS else None


def imported(path: Path, module: str, known: set[str]) -> set[str]:
    """The ampbench modules ``path`` imports anywhere in its body (functions too; relative imports
    resolved; ``from pkg import name`` counts as ``pkg.name`` when that is a module)."""
    is_package = path.name == "__init__.py"
    package = module if is_package else module.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(up + ([node.module] if node.module else []))
            for a in node.names:
                out.add(f"{base}.{a.name}" if f"{base}.{a.name}" in known else base)
        elif (
            isinstance(node, ast.Call)
            and getattr(node.func, "attr", getattr(node.func, "id", "")) == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            out.add(node.args[0].value)
    return {m for m in out if m == "ampbench" or m.startswith("ampbench.")}


def violations(files: dict[str, Path]) -> list[str]:
    """One line per import that goes up (or sideways where the table forbids it)."""
    known = set(module_files()) | set(files)
    bad = []
    for module, path in sorted(files.items()):
        src = layer_of(module)
        for target in sorted(imported(path, module, known)):
            dst = layer_of(target)
            if src is None or dst is None or dst not in MAY_IMPORT[src]:
                bad.append(f"{module} ({src}) imports {target} ({dst})")
    return bad


def test_every_platform_module_is_in_a_layer_folder():
    loose = sorted(m for m in module_files(("platform",)) if layer_of(m) is None)
    assert not loose, f"platform modules outside commands/, composition/ and core/: {loose}"
    assert set(MAY_IMPORT) == set(LAYERS)


def test_imports_only_go_down():
    bad = violations(module_files())
    assert not bad, "imports against the layer table (tests/test_import_layers.py):\n" + "\n".join(bad)


def test_an_import_inside_a_function_that_goes_up_is_found(tmp_path):
    # the checker itself: analysis may not import the composition root, even lazily
    src = tmp_path / "view.py"
    src.write_text(
        "from ampbench.core.errors import UserError\n\n\ndef record():\n"
        "    from ampbench.composition.evaluate import evaluate_run\n    from . import gait\n"
    )
    assert violations({"ampbench.analysis.view": src}) == [
        "ampbench.analysis.view (analysis) imports ampbench.composition.evaluate (composition)"
    ]
    src.write_text("def f():\n    import importlib\n    importlib.import_module('ampbench.algorithms.sac')\n")
    assert violations({"ampbench.envs.fake": src}) == [
        "ampbench.envs.fake (envs) imports ampbench.algorithms.sac (algorithms)"
    ]


def docs_table() -> dict[str, tuple[set[str], tuple[str, ...]]]:
    """docs/architecture.md's Layers table: layer -> (its modules, the layers it may import)."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    section = text.split("\n## Layers", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0] not in ("layer", "") and not set(cells[0]) <= set("-:"):
            rows[cells[0]] = (
                set(re.findall(r"`([^`]+)`", cells[1])),
                tuple(c.strip() for c in cells[2].split(",")),
            )
    return rows


def test_the_docs_layer_table_is_this_table():
    assert docs_table() == {layer: ({f"ampbench.{layer}.*"}, MAY_IMPORT[layer]) for layer in LAYERS}
