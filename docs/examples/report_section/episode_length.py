"""A new report section (docs/extending.md): episode length per group, mean ± std over seeds.

Built from the blocks `ampbench report` uses (``ampbench.analysis``): runs are loaded and grouped
by the config values that differ, each seed's curve is interpolated onto a common grid, and the
figure is drawn like the report's own curves. ``add_to_report`` appends the section to the
report.md that `ampbench report` wrote. Run as a script:

    python docs/examples/report_section/episode_length.py runs/<experiment> ... --out reports/x
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ampbench.analysis import figures
from ampbench.analysis.curves import curves
from ampbench.analysis.runs import group_runs, load_runs

METRIC = "episode_length"


def episode_length_section(folders: list[Path], out: Path, grid_step: float | None = None) -> str:
    """The section as Markdown; its figure goes to ``out/figures/episode_length.png``."""
    runs, _sweeps = load_runs(folders)
    groups, _keys = group_runs(runs)
    have = [g for g in groups if all(METRIC in r.metrics.columns for r in g.runs)]
    lines = ["## Episode length", ""]
    if not have:
        return "\n".join(lines + ["No run logged `episode_length` (no episode ended).", ""])
    cs = curves(have, METRIC, "step", grid_step, normalise=False)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    fig = figures.plot_curves(cs, out / "figures" / f"{METRIC}.png", "Episode length (mean ± std over seeds)")
    lines += [
        f"![episode length](figures/{fig.name})",
        "",
        "| group | seeds | last grid step | mean | std |",
        "|---|---|---|---|---|",
    ]
    for c in cs:
        ok = np.flatnonzero(c.n > 0)
        i = ok[-1]
        lines.append(f"| {c.group} | {int(c.n[i])} | {c.x[i]:g} | {c.mean[i]:.1f} | {c.std[i]:.1f} |")
    return "\n".join(lines + [""])


def add_to_report(folders: list[Path], out: Path, grid_step: float | None = None) -> Path:
    """Append the section to ``out/report.md`` (written before by `ampbench report --out out`)."""
    md = Path(out) / "report.md"
    if not md.is_file():
        raise FileNotFoundError(f"{md}: run `ampbench report ... --out {out}` first")
    md.write_text(
        md.read_text().rstrip("\n") + "\n\n" + episode_length_section(folders, Path(out), grid_step)
    )
    return md


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--grid-step", type=float, default=None)
    args = parser.parse_args()
    print(add_to_report(args.folders, args.out, args.grid_step))
