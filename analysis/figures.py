"""Matplotlib figures of the report (Agg backend): curves, gait diagrams, joint angles, ROM, velocity."""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ampbench.analysis.curves import X_LABELS, Curve  # noqa: E402
from ampbench.analysis.gait import LEFT_JOINTS, GaitStats  # noqa: E402
from ampbench.envs.go2 import robot  # noqa: E402


def _wrapped(title: str, width: int = 72) -> str:
    """A long title on several lines: matplotlib cuts a one-line title at the figure's edge."""
    return "\n".join(textwrap.wrap(title, width))


FEET = robot.LEGS
COLORS = plt.rcParams["axes.prop_cycle"].by_key()["color"]


def _save(fig, path: Path) -> Path:
    """Write a figure as PNG and free it (reports make many figures)."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_curves(cs: list[Curve], path: Path, title: str) -> Path:
    """Mean (line) and population std (band) across seeds of one metric per group."""
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for i, c in enumerate(cs):
        ok = c.n > 0
        col = COLORS[i % len(COLORS)]
        nmax = int(c.n.max()) if c.n.size else 0
        # Markers when the grid is coarse, so that a short run's few points stay visible.
        ax.plot(
            c.x[ok],
            c.mean[ok],
            color=col,
            marker="o" if ok.sum() < 30 else None,
            ms=3,
            label=f"{c.group} (n={nmax} seeds)",
        )
        ax.fill_between(c.x[ok], (c.mean - c.std)[ok], (c.mean + c.std)[ok], color=col, alpha=0.25, lw=0)
    ax.set_xlabel(X_LABELS.get(cs[0].x_key, cs[0].x_key))
    norm = "normalised (global min-max) " if cs[0].normalised else ""
    ax.set_ylabel(f"{norm}{cs[0].metric}")
    ax.set_title(_wrapped(title))
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


def _runs(mask: np.ndarray) -> list[tuple[float, float]]:
    """(start, width) index spans where mask is true, for broken_barh."""
    m = np.r_[False, mask, False].astype(int)
    d = np.diff(m)
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return [(float(s), float(e - s)) for s, e in zip(starts, ends)]


def _contact_axis(ax, stats: GaitStats, reference: GaitStats | None) -> None:
    """Gait diagram: bars where a foot is in stance in most cycles; the reference as outlines."""
    pts = stats.contact.shape[0]
    scale = 100.0 / (pts - 1)
    for k, foot in enumerate(FEET):
        spans = [(s * scale, w * scale) for s, w in _runs(stats.contact[:, k] >= 0.5)]
        ax.broken_barh(spans, (k - 0.35, 0.4), color="tab:blue", label="policy" if k == 0 else None)
        if reference is not None:
            rspans = [(s * scale, w * scale) for s, w in _runs(reference.contact[:, k] >= 0.5)]
            ax.broken_barh(
                rspans,
                (k + 0.05, 0.3),
                facecolor="none",
                edgecolor="black",
                hatch="//",
                label="reference" if k == 0 else None,
            )
    ax.set_yticks(range(len(FEET)), [f"{f} (duty {stats.duty[k]:.2f})" for k, f in enumerate(FEET)])
    ax.set_ylim(-0.5, len(FEET) - 0.5)
    ax.invert_yaxis()
    ax.set_xlim(0, 100)
    ax.set_xlabel("gait cycle (%), from front-left touchdown")
    ax.set_title("foot contacts (stance)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)  # outside: bars fill the axes


def plot_gait_cycle(gaits: list[tuple[GaitStats, GaitStats | None]], path: Path, title: str) -> Path:
    """Per gait (columns): FL hip, thigh, calf angles over the cycle vs reference, and contacts."""
    fig, axes = plt.subplots(4, len(gaits), figsize=(4.8 * len(gaits), 9.5), squeeze=False)
    for col, (st, ref) in enumerate(gaits):
        phase = np.linspace(0, 100, st.fl_mean.shape[0])
        for row, joint in enumerate(("hip", "thigh", "calf")):
            ax = axes[row, col]
            cycles = f"{st.n_cycles} cycle" + ("s" if st.n_cycles != 1 else "")
            ax.plot(phase, st.fl_mean[:, row], color="tab:blue", label=f"policy ({cycles})")
            ax.fill_between(
                phase,
                st.fl_mean[:, row] - st.fl_std[:, row],
                st.fl_mean[:, row] + st.fl_std[:, row],
                color="tab:blue",
                alpha=0.25,
                lw=0,
            )
            if ref is not None:
                rphase = np.linspace(0, 100, ref.fl_mean.shape[0])
                ax.plot(rphase, ref.fl_mean[:, row], "k--", label="reference")
            ax.set_title(f"{st.label}: FL {joint}")
            ax.set_ylabel("angle (rad)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        _contact_axis(axes[3, col], st, ref)
    fig.suptitle(_wrapped(title))
    return _save(fig, path)


def plot_rom(st: GaitStats, ref: GaitStats | None, path: Path, title: str) -> Path:
    """Range of motion per left-side joint, mean ± std over cycles, policy vs reference bars."""
    names = [robot.JOINT_NAMES[j] for j in LEFT_JOINTS]
    x = np.arange(len(names))
    w = 0.38
    fig, ax = plt.subplots(figsize=(7.5, 4.0))
    ax.bar(x - w / 2, st.rom_mean, w, yerr=st.rom_std, capsize=3, label=f"policy ({st.n_cycles} cycles)")
    if ref is not None:
        ax.bar(x + w / 2, ref.rom_mean, w, yerr=ref.rom_std, capsize=3, color="0.6", label="reference")
    ax.set_xticks(x, names)
    ax.set_ylabel("range of motion, max - min per cycle (rad)")
    ax.set_title(_wrapped(title))
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_base_velocity(rollouts: list[tuple[str, dict]], path: Path, title: str) -> Path:
    """Base velocity x (with the command) and z over time through the command schedule."""
    fig, (ax_x, ax_z) = plt.subplots(2, 1, figsize=(7.5, 5.5), sharex=True)
    for i, (name, ev) in enumerate(rollouts):
        col = COLORS[i % len(COLORS)]
        ax_x.plot(ev["time"], ev["base_lin_vel"][:, 0], color=col, lw=1, label=name)
        ax_z.plot(ev["time"], ev["base_lin_vel"][:, 2], color=col, lw=1, label=name)
    ev0 = rollouts[0][1]
    ax_x.plot(ev0["time"], ev0["command"], "k--", lw=1.2, label="command")
    ax_x.set_ylabel("base velocity x (m/s)")
    ax_z.set_ylabel("base velocity z (m/s)")
    ax_z.set_xlabel("time (s)")
    for ax in (ax_x, ax_z):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    ax_x.set_title(_wrapped(title))
    return _save(fig, path)
