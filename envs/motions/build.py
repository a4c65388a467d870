"""Build the shipped clips: dog-gait generator -> keypoint clip -> retargeting -> Go2 clip file."""

from __future__ import annotations

from pathlib import Path

from ampbench.envs.motions.clip import MotionClip
from ampbench.envs.motions.gait import GAITS, generate
from ampbench.envs.motions.library import CLIP_DIR
from ampbench.envs.motions.retarget import RetargetConfig, retarget


def build_clip(name: str, cfg: RetargetConfig | None = None) -> MotionClip:
    """Go2 clip of one shipped gait (``walk`` or ``trot``)."""
    if name not in GAITS:
        raise ValueError(f"motions build: unknown gait {name!r} (known: {sorted(GAITS)})")
    return retarget(generate(GAITS[name]()), cfg or RetargetConfig(), name)


def build_all(out_dir: str | Path = CLIP_DIR, names=tuple(GAITS)) -> list[Path]:
    """Write ``<out_dir>/<name>.npz`` for each gait; same bytes on every run."""
    paths = []
    for name in names:
        path = Path(out_dir) / f"{name}.npz"
        build_clip(name).save(path)
        paths.append(path)
    return paths
