"""Packaging facts a user relies on: import names, the stdlib `platform`, torchrl's extension."""

import subprocess
import sys

from tests.conftest import REPO


def test_stdlib_platform_importable_from_project_root():
    """`platform/` has no __init__.py, so `import platform` in the project root is the stdlib's."""
    code = "import platform, sysconfig; print(platform.__file__); print(sysconfig.get_paths()['stdlib'])"
    mod_file, stdlib = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True
    ).stdout.split()
    assert mod_file.startswith(stdlib) and not mod_file.startswith(str(REPO))


def test_ampbench_imports_from_its_folders():
    import ampbench.algorithms
    import ampbench.analysis
    import ampbench.commands.cli
    import ampbench.envs
    import ampbench.sweeps

    assert ampbench.commands.cli.__file__.endswith("platform/commands/cli.py")
    assert ampbench.algorithms.__file__.endswith("algorithms/__init__.py")


def test_torchrl_cpp_extension_loads():
    """The prioritized sampler needs torchrl's C++ extension, built for one torch version."""
    import torchrl._torchrl as ext
    from torchrl.data import PrioritizedSampler

    assert hasattr(ext, "SumSegmentTreeFp32")
    PrioritizedSampler(max_capacity=16, alpha=0.6, beta=0.4)
