"""A study's plan: compose the `study` group, expand arms x stages x seeds into runs, hash it.

The plan (every run's id, folder, overrides, warm-start source) is written to
``<runs_dir>/studies/<name>/study.yaml`` with a hash of what it would compute; running the study
again with a plan of a different hash is refused (with the diff) unless forced, so a study's
folder never mixes runs of two plans silently.
"""

from __future__ import annotations

import difflib
import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Optional

import yaml
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.errors import HydraException
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from ampbench.core.errors import UserError
from ampbench.composition.study_schema import EXEC_KEYS, StudyConfig

PLAN_FILE = "study.yaml"


@dataclass
class RunSpec:
    id: str  # <stage>/<arm>/seed=<k>, also its folder under the study
    stage: str
    arm: str
    seed: int
    overrides: list[str]  # the run's complete override list
    depends_on: Optional[str] = None  # id of the run it warm-starts from
    rollout: bool = True  # `ampbench eval` once completed
    control_of: Optional[str] = None


@dataclass
class StudyPlan:
    cfg: StudyConfig
    extra: list[str]  # run overrides given on the command line
    runs: list[RunSpec] = field(default_factory=list)
    launcher: list[str] = field(default_factory=list)  # launcher=slurm ...: execution only, not hashed

    @property
    def folder(self) -> Path:
        return Path(self.cfg.runs_dir) / "studies" / self.cfg.name

    def run_dir(self, run: RunSpec) -> Path:
        return self.folder / run.id

    def by_id(self) -> dict[str, RunSpec]:
        return {r.id: r for r in self.runs}

    def document(self) -> dict[str, Any]:
        """What study.yaml holds (without the hash): the study, the extra overrides, the runs."""
        study = {k: v for k, v in asdict(self.cfg).items() if k not in EXEC_KEYS}
        return {"study": study, "extra_overrides": list(self.extra), "runs": [asdict(r) for r in self.runs]}

    def hash(self) -> str:
        text = json.dumps(self.document(), sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def compose_study(overrides: list[str]) -> StudyConfig:
    """The typed study config from ``study=<name>`` and ``study.<key>=...`` overrides."""
    from ampbench.composition import schema

    schema.register()
    GlobalHydra.instance().clear()
    from ampbench.composition.compose import CONFIG_DIR, _one_line

    try:
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base=None):
            cfg = compose(config_name="study_root", overrides=overrides)
        study = OmegaConf.to_object(cfg.study)
    except (HydraException, OmegaConfBaseException, ValueError) as e:
        raise UserError(f"bad study config: {_one_line(e)}") from None
    finally:
        GlobalHydra.instance().clear()
    return study


def split_overrides(overrides: list[str]) -> tuple[list[str], list[str]]:
    """(study overrides: study=... and study.<key>=..., run overrides given to every run)."""
    study, run = [], []
    for o in overrides:
        (study if o.split("=", 1)[0].lstrip("+~").split(".")[0] == "study" else run).append(o)
    if not any(o.split("=", 1)[0] == "study" for o in study):
        raise UserError("which study? pass study=<name> (platform/config/study/: smoke, paper, paper_short)")
    return study, run


def build_plan(overrides: list[str]) -> StudyPlan:
    """Compose the study and expand it into runs; bad stages, arms or run configs raise UserError."""
    study_ov, extra = split_overrides(overrides)
    cfg = compose_study(study_ov)
    _check(cfg)
    from ampbench.commands.study_submit import split_launcher

    cfg.overrides, launcher_in_yaml = split_launcher(list(cfg.overrides))
    extra, launcher = split_launcher(extra)
    plan = StudyPlan(cfg, extra, launcher=[*launcher_in_yaml, *launcher])
    for stage in cfg.stages:
        for arm in cfg.arms:
            if arm.stages and stage.name not in arm.stages:
                continue
            for seed in cfg.seeds:
                plan.runs.append(_run_spec(plan, stage, arm, seed))
    return plan


def _check(cfg: StudyConfig) -> None:
    if not cfg.arms or not cfg.stages:
        raise UserError(f"study {cfg.name}: needs at least one arm and one stage")
    if not cfg.seeds or len(set(cfg.seeds)) != len(cfg.seeds):
        raise UserError(f"study {cfg.name}: seeds must be distinct and non-empty, got {cfg.seeds}")
    for kind, names in (("arm", [a.name for a in cfg.arms]), ("stage", [s.name for s in cfg.stages])):
        bad = [n for n in names if not n or "/" in n or n.startswith(".") or names.count(n) > 1]
        if bad:
            raise UserError(f"study {cfg.name}: bad or repeated {kind} name {bad[0]!r}")
    arms = {a.name for a in cfg.arms}
    seen: list[str] = []
    for stage in cfg.stages:
        if stage.init_from is not None and stage.init_from not in seen:
            raise UserError(
                f"study {cfg.name}: stage {stage.name} init_from={stage.init_from!r} "
                f"is not an earlier stage (earlier: {seen or 'none'})"
            )
        seen.append(stage.name)
    for arm in cfg.arms:
        for ref, what in ((arm.init_from_arm, "init_from_arm"), (arm.control_of, "control_of")):
            if ref is not None and ref not in arms:
                raise UserError(f"study {cfg.name}: arm {arm.name} {what}={ref!r} is not an arm")
        bad = [s for s in arm.stages if s not in seen]
        if bad:
            raise UserError(f"study {cfg.name}: arm {arm.name} names unknown stage {bad[0]!r}")
    if cfg.max_parallel < 1 or cfg.runs_per_gpu < 1:
        raise UserError(
            f"study.max_parallel and study.runs_per_gpu must be >= 1, "
            f"got {cfg.max_parallel} and {cfg.runs_per_gpu}"
        )


def _run_spec(plan: StudyPlan, stage, arm, seed: int) -> RunSpec:
    cfg = plan.cfg
    stage_dir = plan.folder / stage.name / arm.name
    budget = []
    if stage.total_env_steps is not None:
        budget.append(f"total_env_steps={stage.total_env_steps}")
    if stage.seconds is not None:
        budget.append(f"budget.seconds={stage.seconds}")
    ev = stage.eval
    evals = [
        f"eval.interval={ev.interval}",
        f"eval.episodes={ev.episodes}",
        f"eval.seconds_per_command={ev.seconds_per_command}",
    ]
    depends = None
    wiring = []
    if stage.init_from is not None:
        src_arm = arm.init_from_arm or arm.name
        depends = f"{stage.init_from}/{src_arm}/seed={seed}"
        wiring.append(f"init_from='{plan.folder / depends}'")
    managed = [
        f"seed={seed}",
        f"runs_dir={cfg.runs_dir}",
        f"experiment={stage_dir.relative_to(cfg.runs_dir)}",
        f"run_name='seed={seed}'",
        f"++tags.study={cfg.name}",
        f"++tags.stage={stage.name}",
        f"++tags.arm={arm.name}",
        "log.progress=false",
    ]
    if arm.control_of is not None:  # the report tells a control group from the learner it controls
        managed.append(f"++tags.control_of={arm.control_of}")
    overrides = [
        *cfg.overrides,
        *plan.extra,
        *arm.overrides,
        *stage.overrides,
        *budget,
        *evals,
        *wiring,
        *managed,
    ]
    return RunSpec(
        id=f"{stage.name}/{arm.name}/seed={seed}",
        stage=stage.name,
        arm=arm.name,
        seed=seed,
        overrides=overrides,
        depends_on=depends,
        rollout=ev.rollout,
        control_of=arm.control_of,
    )


def validate(plan: StudyPlan) -> None:
    """Compose every distinct (arm, stage) config once: a bad override fails before anything runs."""
    from ampbench.composition.launchers import compose_job

    seen = set()
    for run in plan.runs:
        if (run.stage, run.arm) in seen:
            continue
        seen.add((run.stage, run.arm))
        try:
            compose_job(run.overrides)
        except UserError as e:
            raise UserError(f"study {plan.cfg.name}, run {run.id}: {e}") from None
    if plan.launcher and plan.runs:  # a bad launcher key fails here too, not at the first submission
        from ampbench.commands.study_submit import launcher_config

        try:
            launcher_config(plan.runs[0].overrides, plan.launcher)
        except UserError as e:
            raise UserError(f"study {plan.cfg.name}, {' '.join(plan.launcher)}: {e}") from None


def write_plan(plan: StudyPlan) -> Path:
    from ampbench.core.runstore import atomic_write_text

    doc = {
        "hash": plan.hash(),
        **plan.document(),
        "execution": {**{k: getattr(plan.cfg, k) for k in EXEC_KEYS}, "launcher": list(plan.launcher)},
    }
    path = plan.folder / PLAN_FILE
    atomic_write_text(path, yaml.safe_dump(doc, sort_keys=False, width=200))
    return path


def read_plan_file(folder: Path) -> dict[str, Any]:
    path = Path(folder) / PLAN_FILE
    if not path.is_file():
        raise UserError(f"{folder}: not a study folder ({PLAN_FILE} missing)")
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise UserError(f"corrupt {path}: {str(e).splitlines()[0]}") from None


def runs_of(doc: dict[str, Any]) -> list[RunSpec]:
    return [RunSpec(**r) for r in doc.get("runs", [])]


def check_against_folder(plan: StudyPlan, force: bool) -> None:
    """Refuse a plan that differs from the study folder's (with the diff) unless forced."""
    path = plan.folder / PLAN_FILE
    if not path.is_file():
        return
    old = read_plan_file(plan.folder)
    if old.get("hash") == plan.hash() or force:
        return
    before = yaml.safe_dump(
        {k: v for k, v in old.items() if k not in ("hash", "execution")}, sort_keys=False, width=200
    )
    after = yaml.safe_dump(plan.document(), sort_keys=False, width=200)
    diff = [
        ln
        for ln in difflib.unified_diff(
            before.splitlines(), after.splitlines(), "study.yaml", "new plan", lineterm="", n=1
        )
    ]
    shown = "\n".join(diff[:40]) + ("\n..." if len(diff) > 40 else "")
    raise UserError(
        f"the plan of {plan.folder} changed (hash {old.get('hash')} -> {plan.hash()}); "
        f"pass --force to continue with the new plan (its runs that exist are kept):\n{shown}"
    )
