"""Every `ampbench ...` command in README.md and docs/*.md is run (cpu) or composed (gpu, slurm,
postgres); the rules are in tests/docs_examples/doc_commands.py."""

from __future__ import annotations

import os

import pytest

from tests.conftest import REPO
from tests.docs_examples.doc_commands import (
    DOCS,
    TAGS,
    Workspace,
    cap_ranges,
    extract,
    fenced_blocks,
    repo_paths,
    run_command,
    with_flags,
    with_tiny,
)

ALL = [c for d in DOCS for c in extract(d)]


def test_the_docs_have_commands_of_every_kind():
    kinds = {c.kind for c in ALL}
    assert {"cpu", "gpu", "slurm", "postgres"} <= kinds, kinds
    subs = {c.sub for c in ALL}
    assert {"run", "ls", "resume", "eval", "sweep", "dashboard", "report"} <= subs, subs


def test_every_shell_block_of_these_pages_is_tagged():
    """These pages tag each shell block (cpu, gpu, ...), so the reader sees where it runs."""
    own = ["index", "quickstart", "extending", "reproducing", "scale", "results"]
    for name in own:
        doc = REPO / "docs" / f"{name}.md"
        for start, lang, body in fenced_blocks(doc.read_text()):
            if lang in ("bash", "sh", "shell", "console"):
                first = body[0].strip() if body else ""
                assert first.startswith("#") and first[1:].split()[0] in TAGS, f"{doc.name}:{start}: untagged"


def test_extraction_rules():
    doc = REPO / "tests" / "docs_examples" / "sample.md"
    cmds = extract(doc)
    got = [(c.kind, c.argv) for c in cmds]
    assert got == [
        ("cpu", ["run"]),
        ("cpu", ["ls"]),
        ("gpu", ["run", "seed=0..4"]),
        ("gpu", ["run", "scale=full"]),
        ("slurm", ["run", "launcher=slurm"]),
        ("cpu", ["run", "launcher=slurm", "launcher.local_executor=true"]),
        ("postgres", ["sweep", "sweep=sac_sensitivity", "storage=postgresql://u@h/db"]),
        ("cpu", ["run", "env=gym"]),
        ("cpu", ["run", "init_from=runs/<flat_experiment>"]),
        ("cpu", ["python", "docs/examples/td3_amp/train_td3.py", "env=gym"]),
    ], got
    assert cmds[-3].env == {"PYTHONPATH": "docs/examples/robot"}
    assert cap_ranges(["seed=0..4", "workers=4"]) == ["seed=0..1", "workers=2"]
    assert with_flags(
        ["bench", "env", "--num-envs", "1024", "4096", "--out", "x"], {"--num-envs": ["2"], "--steps": ["5"]}
    ) == ["bench", "env", "--num-envs", "2", "--out", "x", "--steps", "5"]
    assert with_tiny(["run", "total_env_steps=9"], ["total_env_steps=48", "a=1"]) == [
        "run",
        "total_env_steps=48",
        "a=1",
    ]
    assert repo_paths(["hydra.searchpath=[file://docs/examples/x]"]) == [
        f"hydra.searchpath=[file://{REPO}/docs/examples/x]"
    ]


def test_placeholders_pick_matching_experiments(tmp_path):
    ws = Workspace(tmp_path)
    for name in ("sac_amp-flat-1", "ppo_amp-flat-1"):
        (tmp_path / "runs" / name).mkdir(parents=True)
        os.utime(tmp_path / "runs" / name, (1, 1 if name.startswith("sac") else 2))
    assert (
        ws.resolve(["run", "algo=sac_amp", "init_from=runs/<flat experiment>"])[-1]
        == "init_from=runs/sac_amp-flat-1"
    )
    assert ws.resolve(["report", "runs/<experiment>", "runs/<other experiment>"])[1:] == [
        "runs/ppo_amp-flat-1",
        "runs/sac_amp-flat-1",
    ]


@pytest.mark.slow
@pytest.mark.parametrize("doc", [d for d in DOCS if any(c.doc == d for c in ALL)], ids=lambda d: d.name)
def test_doc_commands(doc, tmp_path, monkeypatch):
    """Run (cpu) or compose (others) every command of one document; report all failures at once."""
    monkeypatch.setenv("OMP_NUM_THREADS", "1")  # tiny networks: one thread is fastest on a shared CPU
    ws = Workspace(tmp_path)
    failures = []
    for cmd in (c for c in ALL if c.doc == doc):
        try:
            run_command(cmd, ws)
        except BaseException as e:  # noqa: BLE001 - collect every broken command of the document
            if isinstance(e, KeyboardInterrupt):
                raise
            failures.append(f"{cmd}\n    {type(e).__name__}: {str(e)[-1500:]}")
    assert not failures, "\n".join(failures)
