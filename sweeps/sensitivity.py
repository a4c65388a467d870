"""Sensitivity outputs of a study: importances, slice and parallel-coordinate PNGs, sensitivity.md."""

from __future__ import annotations

import importlib.util
import json
from collections import Counter
from pathlib import Path

import numpy as np
import optuna
from optuna.trial import TrialState

from ampbench.core.errors import UserError

EVALUATORS = ("ped_anova", "fanova")


def check_importance(name: str) -> None:
    """Reject an importance evaluator that is unknown or cannot run here."""
    if name not in EVALUATORS:
        raise UserError(f"sweep.importance must be one of {', '.join(EVALUATORS)}, got {name!r}")
    if name == "fanova" and importlib.util.find_spec("sklearn") is None:
        raise UserError("sweep.importance=fanova needs scikit-learn, which is not installed (use ped_anova)")


def evaluator(name: str):
    """The Optuna importance evaluator of that name."""
    if name == "fanova":
        return optuna.importance.FanovaImportanceEvaluator(seed=0)
    return optuna.importance.PedAnovaImportanceEvaluator()


def _save(axes, path: Path) -> Path:
    """Save the figure of an Optuna matplotlib plot (one Axes or an array of them)."""
    import matplotlib.pyplot as plt

    fig = np.atleast_1d(axes).ravel()[0].figure
    fig.set_size_inches(max(6.0, fig.get_size_inches()[0]), max(4.0, fig.get_size_inches()[1]))
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def importances(study: optuna.Study, name: str) -> dict[str, float]:
    """Parameter importances of the completed trials (normalised to sum to 1)."""
    return optuna.importance.get_param_importances(study, evaluator=evaluator(name))


def write_plots(study: optuna.Study, folder: Path, name: str) -> dict[str, Path]:
    """Importance, slice and parallel-coordinate PNGs (needs at least two completed trials)."""
    import matplotlib

    matplotlib.use("Agg")
    from optuna.visualization import matplotlib as ovm

    out = {
        "slice": _save(ovm.plot_slice(study), folder / "slice.png"),
        "parallel_coordinate": _save(ovm.plot_parallel_coordinate(study), folder / "parallel_coordinate.png"),
    }
    out["importances_png"] = _save(
        ovm.plot_param_importances(study, evaluator=evaluator(name)), folder / "importances.png"
    )
    return out


def best_trials_table(study: optuna.Study, top_k: int) -> list[str]:
    """Markdown rows of the best completed trials, best first."""
    done = [t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))]
    done.sort(key=lambda t: t.value, reverse=study.direction == optuna.study.StudyDirection.MAXIMIZE)
    names = sorted({k for t in done for k in t.params})
    rows = ["| trial | objective | raw | " + " | ".join(names) + " | run |", "|---" * (len(names) + 4) + "|"]
    for t in done[:top_k]:
        raw = ", ".join(f"{v:.4g}" for v in t.user_attrs.get("raw", []))
        cells = [_fmt(t.params.get(n, "")) for n in names]
        runs = ", ".join(t.user_attrs.get("run_dirs", []))
        rows.append(f"| {t.number} | {t.value:.4g} | {raw} | " + " | ".join(cells) + f" | {runs} |")
    return rows


def _fmt(value) -> str:
    """A parameter value for a table cell."""
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def write_sensitivity(study: optuna.Study, folder: Path, cfg) -> dict[str, Path]:
    """Write sensitivity.md (+ importances.json and PNGs when there are enough completed trials)."""
    folder = Path(folder)
    trials = study.get_trials(deepcopy=False)
    counts = Counter(t.state.name for t in trials)
    lines = [
        f"# Sensitivity: study `{study.study_name}`",
        "",
        f"Objective ({cfg.direction}): {study.user_attrs.get('objective', '')}.",
        "",
        "Trials: " + (", ".join(f"{k} {v}" for k, v in sorted(counts.items())) or "none") + ".",
        "",
    ]
    out: dict[str, Path] = {}
    n_done = counts.get("COMPLETE", 0)
    if n_done >= 2:
        try:
            imp = importances(study, cfg.importance)
            (folder / "importances.json").write_text(json.dumps(imp, indent=2))
            out["importances"] = folder / "importances.json"
            out.update(write_plots(study, folder, cfg.importance))
            lines += [
                f"## Parameter importances ({cfg.importance})",
                "",
                "| parameter | importance |",
                "|---|---|",
            ]
            lines += [f"| {k} | {v:.3f} |" for k, v in imp.items()]
            lines += ["", "Plots: `importances.png`, `slice.png`, `parallel_coordinate.png`.", ""]
        except Exception as exc:  # noqa: BLE001 - e.g. too few distinct values: say so, don't invent numbers
            lines += [f"Importances could not be computed: {type(exc).__name__}: {exc}", ""]
    else:
        lines += [f"Importances need at least 2 completed trials (have {n_done}).", ""]
    lines += [f"## Best trials (top {cfg.top_k})", ""] + best_trials_table(study, cfg.top_k) + [""]
    failed = [t for t in trials if t.state == TrialState.FAIL]
    if failed:
        lines += ["## Failed trials", ""]
        lines += [
            f"- trial {t.number}: "
            f"{t.user_attrs.get('error', 'no error recorded (worker stopped: heartbeat went stale)')}"
            for t in failed
        ]
        lines.append("")
    out["md"] = folder / "sensitivity.md"
    out["md"].write_text("\n".join(lines))
    return out
