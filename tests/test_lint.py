"""The formatter and the linter over the whole tree, as configured in pyproject.toml ([tool.ruff])."""

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _ruff(*args: str) -> subprocess.CompletedProcess:
    exe = shutil.which("ruff")
    if exe is None:  # it is in the [test] extras: a missing ruff is a broken install, not a skip
        pytest.fail("ruff is not installed: bash scripts/install-test-deps.sh installs it")
    return subprocess.run([exe, *args], cwd=ROOT, capture_output=True, text=True, timeout=120)


def test_code_is_formatted():
    proc = _ruff("format", "--check", ".")
    assert proc.returncode == 0, "run `ruff format .`:\n" + proc.stdout[-3000:] + proc.stderr[-1000:]


def test_lint_is_clean():
    proc = _ruff("check", "--output-format", "concise", ".")
    assert proc.returncode == 0, "run `ruff check .`:\n" + proc.stdout[-3000:] + proc.stderr[-1000:]
