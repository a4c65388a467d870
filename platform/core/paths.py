"""Where ampbench's packaged files are: the Hydra config tree (``platform/config``), one
definition for the composition root and the sweeps package, which may not import each other."""

from pathlib import Path

CONFIG_DIR = Path(__file__).resolve().parents[1] / "config"  # platform/core/ -> platform/config
