"""study=cpu_flat: the plan (2 learners x 5 seeds + their frozen-policy controls, one
budget, an evaluation of every run), the controls' actor stays as initialised, and one learner's
run with its control, cut to a few iterations, trains and is evaluated through `ampbench study`.

The study itself (20 runs, up to an hour on 2 cores) is not run here: docs/studies.md, "study=cpu_flat".
"""

import json

import pytest

from ampbench.composition.launchers import compose_job
from ampbench.core.runstore import read_metrics
from ampbench.commands.study import build_plan, validate

LEARNERS = {"sac_amp": "sac_amp_frozen", "ppo_amp": "ppo_amp_frozen"}
BUDGET = {"sac_amp": 48_000, "ppo_amp": 96_000}  # transitions per run, learner and control alike
SEEDS = [0, 1, 2, 3, 4]
# a run of the study cut to 2 PPO iterations (24 vectorised steps of its 16 worlds each),
# a metrics row each, evaluated briefly
CUT = [
    "study.stages.0.total_env_steps=768",
    "log.interval=1",
    "study.stages.0.eval.seconds_per_command=0.2",
    "study.stages.0.eval.episodes=1",
    "env.max_episode_steps=20",
]
# a few cheap iterations of a learner built in-process
SHORT = {
    "sac_amp": ["algo.warmup_steps=2", "env.num_envs=4"],
    "ppo_amp": ["algo.num_steps=4", "env.num_envs=4"],
}
LIVE = {"sac_amp": "algo.freeze_actor=false", "ppo_amp": "algo.freeze_actor=false"}


def _managed(overrides: list[str]) -> list[str]:
    """A run's overrides less the ones naming its arm (folder, tags) and freezing its actor."""
    skip = ("experiment=", "++tags.arm=", "++tags.control_of=", "algo.freeze_actor=", "algo.adaptive_lr=")
    return [o for o in overrides if not o.startswith(skip)]


def test_cpu_flat_plan_has_both_learners_their_controls_one_budget_and_evals():
    plan = build_plan(["study=cpu_flat"])
    ids = [r.id for r in plan.runs]
    assert len(ids) == 20 and len(set(ids)) == 20
    runs = plan.by_id()
    for learner, control in LEARNERS.items():
        for seed in SEEDS:
            run, ctl = runs[f"flat/{learner}/seed={seed}"], runs[f"flat/{control}/seed={seed}"]
            assert run.control_of is None and ctl.control_of == learner
            assert f"++tags.control_of={learner}" in ctl.overrides
            # same seed, same budget, same settings: the control differs only in what freezes its actor
            assert _managed(run.overrides) == _managed(ctl.overrides)
            assert f"seed={seed}" in run.overrides and "budget.seconds=300.0" in run.overrides
            assert f"total_env_steps={BUDGET[learner]}" in run.overrides
            assert run.rollout and ctl.rollout and run.depends_on is None
    assert plan.cfg.max_parallel == 2 and [s.name for s in plan.cfg.stages] == ["flat"]
    assert [r.name for r in plan.cfg.reports] == ["flat"] and plan.cfg.reports[0].stages == ["flat"]
    validate(plan)  # every arm's run config composes and passes the run checks


@pytest.mark.parametrize("learner", list(LEARNERS))
def test_cpu_flat_run_config_is_the_cpu_scale_go2_on_flat_ground(learner):
    run = build_plan(["study=cpu_flat"]).by_id()[f"flat/{LEARNERS[learner]}/seed=3"]
    cfg = compose_job(run.overrides)
    assert cfg.env.name == "go2" and cfg.terrain.name == "flat" and list(cfg.motion.clips) == ["walk", "trot"]
    assert cfg.backend.name == "mujoco" and cfg.backend.threads == 1
    assert cfg.env.num_envs == 16
    assert cfg.total_env_steps == BUDGET[learner] and cfg.budget.seconds == 300.0
    assert cfg.seed == 3 and cfg.tags.control_of == learner
    if learner == "sac_amp":
        assert list(cfg.algo.actor.hidden) == [256, 256] and cfg.algo.batch_size == 512
        assert cfg.algo.freeze_actor is True
    else:
        assert list(cfg.algo.actor.hidden) == [128, 128] and cfg.algo.lr == pytest.approx(1e-3)
        assert cfg.algo.freeze_actor is True and cfg.algo.adaptive_lr is False


def _changes(overrides: list[str], iterations: int = 6) -> tuple[float, float]:
    """Largest change of any actor weight and of any discriminator weight over a few iterations."""
    from ampbench.composition.builders import build_run

    learner = build_run(compose_job(overrides)).learner
    actor = learner.actor_net if hasattr(learner, "actor_net") else learner.actor  # PPO's / SAC's acting net
    nets = [list(actor.parameters()), [p for g in learner.amp.parameter_groups() for p in g["params"]]]
    before = [[p.detach().clone() for p in ps] for ps in nets]
    for _ in range(iterations):
        learner.iterate()
    return tuple(max((p - b).abs().max().item() for p, b in zip(ps, bs)) for ps, bs in zip(nets, before))


@pytest.mark.parametrize("learner", list(LEARNERS))
def test_cpu_flat_control_keeps_its_actor_as_initialised_while_its_discriminator_learns(learner, one_thread):
    control = build_plan(["study=cpu_flat"]).by_id()[f"flat/{LEARNERS[learner]}/seed=0"]
    overrides = [*control.overrides, *SHORT[learner]]
    actor, disc = _changes(overrides)
    # SAC's frozen actor group steps at rate 0, PPO's frozen actor gets no gradient: not one bit moves
    assert actor == 0.0 and disc > 1e-6
    # the same run as the learner does move its actor
    assert _changes([*overrides, LIVE[learner]])[0] > 1e-6


@pytest.mark.slow
def test_cpu_flat_learner_and_its_control_train_through_the_study_cli(cli, tmp_path):
    args = ["study=cpu_flat", f"study.runs_dir={tmp_path / 'runs'}", "study.seeds=[0]", *CUT]
    out = cli("study", *args, "--only", "flat/ppo_amp*", cwd=tmp_path).stdout
    folder = tmp_path / "runs" / "studies" / "cpu_flat" / "flat"
    for arm in ("ppo_amp", "ppo_amp_frozen"):
        run = folder / arm / "seed=0"
        meta = json.loads((run / "meta.json").read_text())
        assert meta["status"] == "completed" and meta["stopped_by"] == "steps", (arm, out[-2000:])
        rows = read_metrics(run / "metrics.csv")
        assert rows[-1]["env_steps"] == 768 and all("style_score" in r for r in rows)
        assert (run / "eval.npz").is_file()
    assert not (folder / "sac_amp").exists()  # --only ran that learner's part of the plan alone
