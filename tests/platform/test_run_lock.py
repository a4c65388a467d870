"""The run folder's writer lock (ampbench.core.runlock) and the run store's failure-safe writes."""

import errno
import json
import os
import socket
import subprocess
import sys
import time

import pytest
import torch

from ampbench.core.errors import UserError
from ampbench.core.runlock import LOCK_FILE, LockLost, RunLock, RunLocked, ensure_free, owner
from ampbench.core.runstore import atomic_write_bytes, first_mismatch, remove_temp_files, RunStore


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _write_lock(run, **fields):
    run.mkdir(parents=True, exist_ok=True)
    data = {
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "started": time.time(),
        "heartbeat": time.time(),
        "token": "other",
        **fields,
    }
    (run / LOCK_FILE).write_text(json.dumps(data))


def test_second_writer_is_refused_naming_the_owner(tmp_path):
    run = tmp_path / "r"
    lock = RunLock(run).acquire()
    assert owner(run).pid == os.getpid() and owner(run).host == socket.gethostname()
    with pytest.raises(RunLocked, match=f"pid {os.getpid()}") as e:
        RunLock(run).acquire()
    assert isinstance(e.value, UserError) and "ampbench unlock" in str(e.value)
    with pytest.raises(RunLocked):
        ensure_free(run)
    lock.release()
    assert owner(run) is None and not (run / LOCK_FILE).exists()
    RunLock(run).acquire().release()  # free again


def test_lock_of_a_dead_process_on_this_host_is_taken_over(tmp_path):
    run = tmp_path / "r"
    _write_lock(run, pid=_dead_pid())
    notes = []
    lock = RunLock(run).acquire(note=notes.append)
    assert owner(run).token == lock.me.token
    assert len(notes) == 1 and "is gone" in notes[0]


def test_other_host_lock_is_stale_only_by_its_heartbeat(tmp_path):
    run = tmp_path / "r"
    _write_lock(run, host="node-elsewhere", pid=1, heartbeat=time.time() - 50)
    with pytest.raises(RunLocked, match="node-elsewhere pid 1"):
        RunLock(run, stale_s=100).acquire()
    notes = []
    RunLock(run, stale_s=20).acquire(note=notes.append)
    assert "heartbeat 50 s old" in notes[0] and "run.lock_stale_s=20" in notes[0]


def test_refresh_writes_heartbeat_and_notices_a_takeover(tmp_path):
    run = tmp_path / "r"
    lock = RunLock(run, refresh_s=0).acquire()
    first = owner(run).heartbeat
    time.sleep(0.01)
    lock.refresh()
    assert owner(run).heartbeat > first and owner(run).token == lock.me.token
    _write_lock(run, host="node-b", pid=7)  # someone judged us stale and took the folder
    with pytest.raises(LockLost, match="node-b pid 7"):
        lock.refresh()
    lock.release()  # not ours any more: left in place
    assert owner(run).host == "node-b"


def test_a_half_written_lock_file_counts_as_fresh_until_the_limit(tmp_path):
    run = tmp_path / "r"
    run.mkdir()
    (run / LOCK_FILE).write_text("")  # a writer killed between create and write
    with pytest.raises(RunLocked):
        RunLock(run, stale_s=30).acquire()
    old = time.time() - 60
    os.utime(run / LOCK_FILE, (old, old))
    RunLock(run, stale_s=30).acquire(note=lambda _: None)


def test_failed_write_keeps_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    target = tmp_path / "f.bin"
    atomic_write_bytes(target, b"old")

    def full_disk(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full_disk)
    with pytest.raises(OSError, match="No space"):
        atomic_write_bytes(target, b"new")
    assert target.read_bytes() == b"old" and os.listdir(tmp_path) == ["f.bin"]


def test_temp_files_of_interrupted_writes_are_removed(tmp_path):
    (tmp_path / "checkpoints").mkdir()
    for name in (".meta.json.tmp123", "checkpoints/.last.pt.tmp9", "metrics.csv", "checkpoints/last.pt"):
        (tmp_path / name).write_bytes(b"x")
    removed = sorted(p.name for p in remove_temp_files(tmp_path))
    assert removed == [".last.pt.tmp9", ".meta.json.tmp123"]
    assert (tmp_path / "metrics.csv").exists() and (tmp_path / "checkpoints/last.pt").exists()


def test_checkpoint_errors_are_one_line(tmp_path):
    store = RunStore(tmp_path)
    store.checkpoint_path.parent.mkdir()
    store.checkpoint_path.write_bytes(b"")
    with pytest.raises(UserError, match=r"corrupt checkpoint .*last.pt: the file is empty$"):
        store.load_checkpoint()
    torch.save({"weights": torch.zeros(2)}, store.checkpoint_path)
    with pytest.raises(UserError, match="not an ampbench checkpoint"):
        store.load_checkpoint()


def test_first_mismatch_names_the_key():
    run = {"actor": {"0.weight": torch.zeros(32, 3)}, "loss": {"q": torch.zeros(4)}}
    assert (
        first_mismatch(run, {"actor": {"0.weight": torch.zeros(64, 3)}, "loss": {"q": torch.zeros(4)}})
        == "key 'actor.0.weight' has shape [64, 3] in the checkpoint, [32, 3] in this run"
    )
    assert (
        first_mismatch(run, {"actor": {"0.weight": torch.zeros(32, 3)}})
        == "key 'loss.q' is missing from the checkpoint"
    )
    assert first_mismatch(run, {"actor": {"0.weight": torch.zeros(32, 3)}}, parts="actor") is None
    assert first_mismatch(run, run) is None
