"""What a sweep user sees: a console line per finished trial, a per-trial time limit, and
scale=cpu's narrower search space."""

from __future__ import annotations

import pytest
from optuna.trial import TrialState

from ampbench.commands.cmd_sweep import sweep_platform

pytestmark = pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning")

# 40 env steps of a tiny SAC on Pendulum: a couple of seconds per trial
TRIAL = [
    "total_env_steps=40",
    "env.num_envs=1",
    "algo.updates_per_step=1",
    "log.interval=20",
    "algo.warmup_steps=20",
    "algo.actor.hidden=[16,16]",
    "algo.critic.hidden=[16,16]",
    "replay.capacity=1000",
    "sweep.params.algo.batch_size.choices=[16]",
    "sweep.pruner=none",
]


def _prepare(folder, *extra):
    from ampbench.sweeps.runner import prepare

    return prepare(["sweep=pendulum_smoke", f"sweep.folder={folder}", *TRIAL, *extra], sweep_platform())


def test_each_finished_trial_prints_a_line(tmp_path, capsys):
    from ampbench.sweeps.worker import run_worker

    cfg, folder, study = _prepare(tmp_path / "s", "sweep.n_trials=1")
    assert run_worker(folder, 0, sweep_platform()) == 1
    (t,) = study.get_trials()
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("trial 0:"))
    assert t.state == TrialState.COMPLETE
    assert line.startswith(f"trial 0: COMPLETE value={t.value:.4g} ")
    assert f"algo.actor_lr={t.params['algo.actor_lr']:.4g}" in line and "algo.batch_size=16" in line


def test_a_trial_past_its_time_limit_is_pruned_and_says_why(tmp_path, capsys):
    import json
    from pathlib import Path

    from ampbench.sweeps.worker import run_worker

    # a limit every run passes at its first metrics row (step 20 of 40)
    cfg, folder, study = _prepare(tmp_path / "s", "sweep.n_trials=1", "sweep.trial_timeout_s=1e-6")
    assert run_worker(folder, 0, sweep_platform()) == 1
    (t,) = study.get_trials()
    assert t.state == TrialState.PRUNED
    run = Path(t.user_attrs["run_dirs"][0])
    assert json.loads((run / "meta.json").read_text())["status"] == "pruned"
    out = capsys.readouterr().out
    assert (
        "trial 0: PRUNED value=- " in out
        and "trial time limit sweep.trial_timeout_s=1e-06 reached at step" in out
    )


def test_a_non_positive_time_limit_is_refused_before_the_folder(tmp_path):
    from ampbench.core.errors import UserError

    with pytest.raises(UserError, match=r"sweep.trial_timeout_s=0: must be > 0"):
        _prepare(tmp_path / "s", "sweep.trial_timeout_s=0")
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize("scale, choices", [("cpu", [128, 256, 512]), ("full", [1024, 4096, 16384])])
def test_scale_cpu_narrows_the_sac_sensitivity_batches(scale, choices):
    from ampbench.sweeps.compose import compose_sweep, split_tokens
    from ampbench.sweeps.runner import params_for_scale
    from ampbench.sweeps.space import parse_space

    cfg = compose_sweep(split_tokens(["sweep=sac_sensitivity"]))
    params = params_for_scale(cfg, ["algo=sac_amp", f"scale={scale}"])
    space = {p.name: p for p in parse_space(params)}
    assert list(space["algo.batch_size"].choices) == choices
    # the rest of the space is untouched (a nested group merges key by key)
    assert set(space) == {p.name for p in parse_space(cfg.params)}
