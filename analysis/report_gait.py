"""The report's gait section: per group, pooled cycles of its eval rollouts against the reference."""

from __future__ import annotations

from functools import partial
from pathlib import Path

import numpy as np

from ampbench.analysis import figures
from ampbench.analysis.config import AnalysisConfig
from ampbench.analysis.gait import (
    LEFT_JOINTS,
    GaitSegment,
    GaitStats,
    command_segments,
    dtw_to_reference,
    summarise,
)
from ampbench.analysis.runs import Group, seed_list
from ampbench.analysis.snapshots import pick_frames, render_snapshots
from ampbench.analysis.sources import load_clips, load_eval, reference_segment, rollout_segments
from ampbench.envs.go2 import robot
from ampbench.core.errors import UserError


def _clip_names(group: Group) -> list[str]:
    """The reference clips a group trained on (its config's motion.clips), walk+trot by default."""
    clips = group.runs[0].flat.get("motion.clips")
    return list(clips) if clips else ["walk", "trot"]


def _fmt_pm(mean: float, std: float, digits: int = 3) -> str:
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def gait_rows(label: str, st: GaitStats, ref: GaitStats | None, dtw: tuple[float, float]) -> list[dict]:
    """Table rows for one gait: cycles, cycle time, duty factors, ROM per joint vs the reference."""
    rows = [
        {
            "quantity": "gait cycles (count)",
            "policy": str(st.n_cycles),
            "reference": str(ref.n_cycles) if ref else "–",
        },
        {
            "quantity": "cycle time (s)",
            "policy": _fmt_pm(*st.cycle_time),
            "reference": _fmt_pm(*ref.cycle_time) if ref else "–",
        },
        {
            "quantity": "duty factor FL/FR/RL/RR",
            "policy": " / ".join(f"{d:.2f}" for d in st.duty),
            "reference": " / ".join(f"{d:.2f}" for d in ref.duty) if ref else "–",
        },
    ]
    for k, j in enumerate(LEFT_JOINTS):
        rows.append(
            {
                "quantity": f"ROM {robot.JOINT_NAMES[j]} (rad)",
                "policy": _fmt_pm(st.rom_mean[k], st.rom_std[k]),
                "reference": _fmt_pm(ref.rom_mean[k], ref.rom_std[k]) if ref else "–",
            }
        )
    rows.append(
        {
            "quantity": "DTW to reference, all joints (rad per step)",
            "policy": _fmt_pm(*dtw) if np.isfinite(dtw[0]) else "–",
            "reference": "0",
        }
    )
    return [dict(r, gait=label) for r in rows]


def _pool(group: Group, cfg: AnalysisConfig, speeds: dict[str, float]):
    """Eval rollouts of the group's runs and their segments pooled by gait label."""
    evals, pooled = [], {}
    for run in group.runs:
        if run.eval_path is None:
            continue
        ev = load_eval(run.eval_path, run.name)
        evals.append((run, ev))
        for seg in rollout_segments(ev, cfg, speeds):
            pooled.setdefault(seg.label, []).append(seg)
    return evals, pooled


def terrain_note(evals) -> str:
    """Where the rollouts walked, for the figure titles ("" on flat ground or an older eval.npz)."""
    cells = set()
    for _, ev in evals:
        if str(ev.get("terrain_name", "flat")) != "wave":
            continue
        level = int(np.asarray(ev["terrain_cell"])[0])
        amp, lam = float(np.median(ev["terrain_amplitude"])), float(np.median(ev["terrain_wavelength"]))
        cells.add(f"wave level {level} (surface 0-{200 * amp:.1f} cm, wavelength {lam:.2f} m)")  # 2 A high
    return f", on {' / '.join(sorted(cells))}" if cells else ""


def _fig_path(fig_dir: Path, slug: str, name: str) -> Path:
    """A figure's path: ``<fig_dir>/<slug>_<name>``."""
    return fig_dir / f"{slug}_{name}"


def gait_section(group: Group, cfg: AnalysisConfig, fig_dir: Path, slug: str, snapshots: bool = True) -> dict:
    """Figures, tables and notes of one group's gait analysis (empty with a note without eval.npz)."""
    out = {"group": group.label, "figures": [], "rows": [], "notes": []}
    clips, why = load_clips(_clip_names(group))
    if why:
        out["notes"].append(why + ": the gait figures show the policy only")
    speeds = {n: c.mean_forward_speed for n, c in clips.items()}
    refs: dict[str, GaitSegment] = {n: reference_segment(c, cfg) for n, c in clips.items()}
    evals, pooled = _pool(group, cfg, speeds)
    if not evals:
        out["notes"].append("no eval.npz in this group's runs: run `ampbench eval <run>` to record rollouts")
        return out
    names = sorted({str(ev.get("terrain_name", "flat")) for _, ev in evals})  # older eval.npz: flat
    where = terrain_note(evals) or f", on {' / '.join(names)} terrain"
    # captions say over how many seeds' eval rollouts the cycles are pooled
    seeds = sorted({str(r.seed) for r, _ in evals})
    over = f"cycles pooled over {seed_list(seeds)}"
    fig = partial(_fig_path, fig_dir, slug)
    gaits = []
    for label, segs in pooled.items():
        gait = _gait_label(out, group, cfg, label, segs, refs.get(label), fig, where, over)
        if gait is not None:
            gaits.append(gait)
    _overview_figures(out, group, evals, gaits, fig, where, over, seeds)
    if snapshots:
        _snapshot_figure(out, evals, cfg, fig("snapshots.png"), where)
    return out


def _gait_label(out, group, cfg, label, segs, ref_seg, fig, where: str, over: str):
    """One gait label's table rows and ROM figure into ``out``; its (policy, reference) stats or None."""
    try:
        st = summarise(label, segs, cfg.cycle_points)
    except UserError as exc:
        out["notes"].append(str(exc))
        return None
    ref = summarise(ref_seg.label, [ref_seg], cfg.cycle_points) if ref_seg and ref_seg.cycles else None
    costs = [c for s in segs for c in dtw_to_reference(s, ref_seg)] if ref_seg else []
    dtw = (float(np.mean(costs)), float(np.std(costs))) if costs else (np.nan, np.nan)
    out["rows"] += gait_rows(label, st, ref, dtw)
    rom_path = figures.plot_rom(
        st,
        ref,
        fig(f"rom_{label.replace(' ', '_')}.png"),
        f"{group.label}: joint ROM, left side, {label}{where} (mean ± std over cycles)",
    )
    out["figures"].append(
        {
            "title": f"Range of motion of the left legs' joints, {label}{where}; "
            f"mean ± std over gait cycles, {over}",
            "path": rom_path,
        }
    )
    return st, ref


def _overview_figures(out, group, evals, gaits, fig, where: str, over: str, seeds) -> None:
    """The gait-cycle figure (first, when any gait was summarised) and the base-velocity figure."""
    if gaits:
        p = figures.plot_gait_cycle(
            gaits,
            fig("gait_cycle.png"),
            f"{group.label}: front-left joint angles and foot contacts over a gait cycle{where}",
        )
        out["figures"].insert(
            0,
            {
                "title": f"Front-left joint rotations and foot contacts over a gait cycle{where}; {over}",
                "path": p,
            },
        )
    p = figures.plot_base_velocity(
        [(r.name, ev) for r, ev in evals],
        fig("base_velocity.png"),
        f"{group.label}: base velocity through the command schedule",
    )
    out["figures"].append(
        {
            "title": f"Base velocity x and z through the command schedule{where}; one line per "
            f"seed's eval rollout ({len(seeds)} seeds: {', '.join(seeds)})",
            "path": p,
        }
    )


def _snapshot_figure(out, evals, cfg, snap: Path, where: str) -> None:
    """Snapshots of the first run's eval rollout, or a note why they are missing."""
    run, ev = evals[0]
    frames = pick_frames(ev, command_segments(ev["command"], ev["dt"], cfg.settle_time))
    why = render_snapshots(run.eval_path, frames, snap)
    if why:
        out["notes"].append(f"snapshots missing: {why}")
    else:
        out["figures"].append(
            {"title": f"Snapshots of {run.name}'s eval rollout (1 seed: {run.seed}){where}", "path": snap}
        )
