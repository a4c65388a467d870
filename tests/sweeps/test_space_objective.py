"""Search-space parsing/validation and the objective reduction of a metrics table."""

from __future__ import annotations

import math

import optuna
import pandas as pd
import pytest

from ampbench.core.errors import RunPruned, UserError
from ampbench.sweeps.objective import PruningCallback, check_objective, normalise, reduce_metric
from ampbench.sweeps.space import parse_param, parse_space, to_overrides


@pytest.mark.parametrize(
    "spec, words",
    [
        ({"type": "float", "low": 1.0, "high": 1.0}, "empty range"),
        ({"type": "float", "low": 2.0, "high": 1.0}, "empty range"),
        ({"type": "int", "low": 5, "high": 1}, "empty range"),
        ({"type": "float", "low": 0.0, "high": 1.0, "log": True}, "low > 0"),
        ({"type": "categorical", "choices": []}, "non-empty"),
        ({"type": "float", "low": 0.0}, "'high' is required"),
        ({"type": "float", "low": 0.0, "high": 1.0, "lo": 3}, "unknown field"),
        ({"type": "normal", "low": 0.0, "high": 1.0}, "type must be"),
        ({"type": "float", "low": "a", "high": 1.0}, "must be a number"),
        ({"type": "float", "low": 0.0, "high": 1.0, "step": 2.0}, "step"),
    ],
)
def test_bad_specs_are_one_line_user_errors(spec, words):
    with pytest.raises(UserError) as e:
        parse_param("algo.tau", spec)
    assert words in str(e.value) and "algo.tau" in str(e.value) and "\n" not in str(e.value)


def test_empty_space_is_an_error():
    with pytest.raises(UserError, match="empty"):
        parse_space({})


def test_nested_and_dotted_keys_flatten_alike():
    nested = parse_space(
        {
            "algo": {"tau": [0.01, 0.1], "amp": {"lr": {"type": "float", "low": 1e-4, "high": 1e-3}}},
            "replay": {"type": "categorical", "choices": ["uniform", "recent"]},
        }
    )
    assert [p.key for p in nested] == ["algo.tau", "algo.amp.lr", "replay"]
    with pytest.raises(UserError, match="given twice"):
        parse_space({"algo": {"tau": [0.1, 0.2]}, "algo.tau": [0.1, 0.2]})


def test_grid_and_suggest_follow_the_spec():
    space = parse_space(
        {
            "a": {"type": "int", "low": 1, "high": 5, "step": 2},
            "b": [256, 1024],
            "c": {"type": "float", "low": 0.0, "high": 1.0, "step": 0.5},
        }
    )
    assert [p.grid() for p in space] == [[1, 3, 5], [256, 1024], [0.0, 0.5, 1.0]]
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(20):
        trial = study.ask()
        a, b, c = (p.suggest(trial) for p in space)
        assert a in (1, 3, 5) and b in (256, 1024) and c in (0.0, 0.5, 1.0)
        study.tell(trial, 0.0)
    log = parse_param("lr", {"type": "float", "low": 1e-5, "high": 1e-2, "log": True})
    with pytest.raises(UserError, match="needs 'step'"):
        log.grid()


def test_ratio_parameter_multiplies_its_reference():
    space = parse_space(
        {
            "algo.amp.lambda_amp": {"type": "float", "low": 0.1, "high": 1.0},
            "algo.amp.lambda_grad": {
                "type": "float",
                "low": 0.01,
                "high": 10.0,
                "log": True,
                "times": "algo.amp.lambda_amp",
            },
            "algo.amp.style_weight": {
                "type": "float",
                "low": 0.1,
                "high": 1.0,
                "times": "algo.amp.task_weight",
            },
        }
    )
    assert space[1].name == "algo.amp.lambda_grad/algo.amp.lambda_amp"
    values = {
        "algo.amp.lambda_amp": 0.5,
        "algo.amp.lambda_grad/algo.amp.lambda_amp": 4.0,
        "algo.amp.style_weight/algo.amp.task_weight": 2.0,
    }
    over = to_overrides(space, values, lookup={"algo.amp.task_weight": 0.4}.__getitem__)
    assert over == ["algo.amp.lambda_amp=0.5", "algo.amp.lambda_grad=2.0", "algo.amp.style_weight=0.8"]


def _table():
    return pd.DataFrame(
        {"step": [1, 2, 3, 4, 5], "env_steps": [10, 20, 30, 40, 50], "task_reward": [0.0, 1.0, 2.0, 3.0, 4.0]}
    )


def test_reductions_of_a_metrics_table():
    t = _table()
    assert reduce_metric(t, "task_reward", "last", 0.2) == 4.0
    assert reduce_metric(t, "task_reward", "last_fraction", 0.4) == 3.5
    assert reduce_metric(t, "task_reward", "last_fraction", 0.01) == 4.0  # at least one row
    assert reduce_metric(t, "task_reward", "auc", 0.2) == pytest.approx(2.0)  # trapezoid / span
    uneven = pd.DataFrame({"env_steps": [0, 10, 100], "r": [0.0, 1.0, 1.0]})
    assert reduce_metric(uneven, "r", "auc", 0.2) == pytest.approx((5 + 90) / 100)
    with pytest.raises(KeyError, match="columns: step, env_steps, task_reward"):
        reduce_metric(t, "style_score", "last", 0.2)
    assert normalise(3.0, [1.0, 5.0]) == 0.5 and normalise(9.0, [1.0, 5.0]) == 2.0


@pytest.mark.parametrize(
    "reduce, fraction, bounds", [("mean", 0.2, [0, 1]), ("auc", 0.0, [0, 1]), ("auc", 0.2, [1, 1])]
)
def test_bad_objective_definitions(reduce, fraction, bounds):
    with pytest.raises(UserError):
        check_objective(reduce, fraction, bounds)


def test_pruning_callback_reports_and_raises_run_pruned():
    study = optuna.create_study(
        direction="maximize", pruner=optuna.pruners.MedianPruner(n_startup_trials=1, n_warmup_steps=0)
    )
    good = study.ask()
    cb = PruningCallback(good, "r", "last", 0.2, [0.0, 10.0])
    for step in range(1, 4):
        cb.on_log(step, {"step": step, "env_steps": step, "r": 10.0})
    assert good.storage.get_trial(good._trial_id).intermediate_values == {1: 1.0, 2: 1.0, 3: 1.0}
    study.tell(good, 1.0)
    bad = study.ask()
    cb = PruningCallback(bad, "r", "last", 0.2, [0.0, 10.0])
    cb.on_log(0, {"step": 0})  # the metric is not there yet: nothing reported
    with pytest.raises(RunPruned, match="step 1"):
        cb.on_log(1, {"step": 1, "env_steps": 1, "r": 0.0})
    assert cb.pruned_at == 1 and not math.isnan(cb.rows[-1]["r"])
