"""Run store: atomic writes, metrics rows, checkpoints."""

import os

import pytest
import torch
from omegaconf import OmegaConf

from ampbench.core.errors import UserError
from ampbench.core.runstore import MetricsWriter, RunStore, atomic_write_text, read_metrics


def test_metrics_rows_append_and_widen(tmp_path):
    w = MetricsWriter(tmp_path / "metrics.csv")
    w.append({"step": 1, "env_steps": 4, "task_reward": 0.5})
    w.append({"step": 2, "env_steps": 8, "task_reward": 0.25, "eval_return": -3.0})
    w.append({"step": 3, "env_steps": 12, "task_reward": 0.125})
    rows = read_metrics(tmp_path / "metrics.csv")
    assert [r["step"] for r in rows] == [1, 2, 3]
    assert "eval_return" not in rows[0] and rows[1]["eval_return"] == -3.0
    w2 = MetricsWriter(tmp_path / "metrics.csv")  # reopened after a crash
    w2.truncate_after(2)
    assert [r["step"] for r in read_metrics(tmp_path / "metrics.csv")] == [1, 2]


def test_corrupt_metrics_name_the_file(tmp_path):
    f = tmp_path / "metrics.csv"
    f.write_text("wall,x\n1,2\n")
    with pytest.raises(UserError, match="corrupt metrics file .*metrics.csv"):
        read_metrics(f)


def test_atomic_write_leaves_no_temporary_files(tmp_path):
    atomic_write_text(tmp_path / "a.json", "{}")
    atomic_write_text(tmp_path / "a.json", '{"x": 1}')
    assert os.listdir(tmp_path) == ["a.json"]
    assert (tmp_path / "a.json").read_text() == '{"x": 1}'


def test_checkpoint_round_trip_and_corruption(tmp_path):
    store = RunStore.create(tmp_path / "run", OmegaConf.create({"seed": 1}), {"device": "cpu"})
    assert store.meta()["status"] == "running"
    state = {
        "learner": {"w": torch.arange(3.0), "opt": {"state": {}, "param_groups": [{"lr": 0.1}]}},
        "step": 7,
    }
    store.save_checkpoint(state)
    back = store.load_checkpoint()
    assert torch.equal(back["learner"]["w"], torch.arange(3.0)) and back["step"] == 7
    store.checkpoint_path.write_bytes(store.checkpoint_path.read_bytes()[:40])
    with pytest.raises(UserError, match="corrupt checkpoint"):
        store.load_checkpoint()
    with pytest.raises(UserError, match="exists"):
        RunStore.create(tmp_path / "run", OmegaConf.create({}), {})


def test_status_changes_keep_provenance(tmp_path):
    store = RunStore.create(tmp_path / "r", OmegaConf.create({}), {"git_commit": "abc"})
    store.set_status("failed", error="boom")
    meta = store.meta()
    assert meta["status"] == "failed" and meta["error"] == "boom" and meta["git_commit"] == "abc"
    assert meta["end_time"] >= meta["start_time"]
