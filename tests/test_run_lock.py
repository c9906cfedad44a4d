"""Runs never mix: one live run per output folder (a second one ends with exit 2, naming the
folder and the live run's PID; a killed run's lock is taken over), no run into the current
folder, and a resume of another spec is refused even when the previous run died before it
wrote its run files (the trial checkpoints' own spec files decide)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from odin_mj.apps.outputs import prepare_output_dir
from odin_mj.apps.runlock import LOCK_FILE, FolderInUse, process_start_time, run_lock
from odin_mj.apps.train import run_trial, train
from odin_mj.apps.trial import SPEC_FILE, TrainConfig, resume_conflict
from odin_mj.cli import main

HOLD = "import sys, time; from odin_mj.apps.runlock import run_lock\n" + (
    "with run_lock(sys.argv[1]):\n    print('held', flush=True)\n    time.sleep(60)\n"
)


def _holder(folder: Path) -> subprocess.Popen:
    """Another process holding `folder`'s lock (as a live run would)."""
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(folder)], stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout.readline().strip() == "held"
    return proc


def test_a_live_run_holds_its_folder_and_a_killed_ones_lock_is_taken_over(tmp_path):
    other = _holder(tmp_path)
    try:
        # The owner's PID and start time are in the lock file, for the message.
        assert (tmp_path / LOCK_FILE).read_text().split() == [
            str(other.pid),
            str(process_start_time(other.pid)),
        ]
        with pytest.raises(FolderInUse, match=rf"{tmp_path}.*live run \(PID {other.pid}\)"):
            with run_lock(tmp_path):
                pass
    finally:
        other.send_signal(signal.SIGKILL)  # dies holding it: the kernel lets the lock go
        other.wait()
    assert (tmp_path / LOCK_FILE).exists()  # left behind, but no longer held
    with run_lock(tmp_path):
        assert (tmp_path / LOCK_FILE).read_text().split()[0] == str(os.getpid())
        with run_lock(tmp_path):  # re-entrant within one process
            pass
        assert (tmp_path / LOCK_FILE).exists()
    assert not (tmp_path / LOCK_FILE).exists()  # a finished run leaves only its outputs


@pytest.mark.parametrize(
    "argv",
    [
        ["train", "obstacle-avoidance", "--dof", "all", "--trials", "1", "--episodes", "1"],
        ["sweep", "obstacle-avoidance", "--dof", "all", "--learner-set", "gamma=[0.9,0.8]"],
        ["benchmark", "--paths", "random:1", "--seconds", "5", "--workers", "1"],
        ["compare", "--seconds", "5", "--seeds", "1"],
        ["mission", "--seconds", "5", "--no-video"],
    ],
    ids=lambda argv: argv[0],
)
def test_a_second_run_into_a_live_runs_folder_ends_with_exit_2(tmp_path, capsys, argv):
    out = tmp_path / "run"
    out.mkdir()
    other = _holder(out)
    try:
        t0 = time.perf_counter()
        rc = main([*argv, "--out", str(out)])
        elapsed = time.perf_counter() - t0
    finally:
        other.kill()
        other.wait()
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc == 2, err
    assert len(lines) == 1 and f"{out} is in use by a live run (PID {other.pid})" in lines[0]
    assert elapsed < 30  # at the door, not after the work
    assert sorted(p.name for p in out.iterdir()) == [LOCK_FILE]  # nothing of the second run


@pytest.mark.parametrize("out", ["", ".", "./"])
def test_the_current_folder_is_no_output_folder(tmp_path, monkeypatch, out):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match="current folder|empty"):
        prepare_output_dir(out)
    with pytest.raises(ValueError, match="current folder|empty"):
        train(TrainConfig("obstacle-avoidance", "all", trials=1, episodes=1), out)
    assert list(tmp_path.iterdir()) == []


def test_benchmark_refuses_an_empty_out_with_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    rc = main(["benchmark", "--paths", "random:1", "--seconds", "5", "--out", ""])
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert rc == 2 and len(lines) == 1, lines
    assert lines[0].startswith("odin-mj benchmark: error: ")
    assert list(tmp_path.iterdir()) == []


def test_a_run_that_died_before_its_run_files_still_refuses_another_seed(tmp_path):
    """Only trial checkpoints (and their spec files) are left: no spec.json, no
    convergence.json. Another seed is refused at the door, naming the field; the same spec
    (grown by episodes) resumes."""
    cfg = TrainConfig("obstacle-avoidance", "all", trials=1, episodes=1, iterations=3)
    run_trial(cfg, 0, tmp_path)
    assert not (tmp_path / SPEC_FILE).exists()
    assert not (tmp_path / "convergence.json").exists()
    other = TrainConfig("obstacle-avoidance", "all", trials=1, episodes=1, iterations=3, seed=1)
    assert resume_conflict(tmp_path, other) == "trials/trial_00.spec.json: seed: 0 -> 1"
    with pytest.raises(ValueError, match=r"another configuration \(trials/trial_00.*seed: 0 -> 1"):
        train(other, tmp_path)
    assert not (tmp_path / SPEC_FILE).exists()  # refused before anything was written
    assert resume_conflict(tmp_path, TrainConfig(**{**cfg.to_dict(), "episodes": 2})) is None


def test_a_run_killed_after_its_spec_file_refuses_another_learner(tmp_path):
    cfg = TrainConfig("obstacle-avoidance", "all", trials=1, episodes=1, iterations=3)
    train(cfg, tmp_path)
    (tmp_path / "convergence.json").unlink()  # as if killed before its last write
    other = TrainConfig("obstacle-avoidance", "all", trials=1, episodes=1, iterations=3)
    other = TrainConfig(**{**other.to_dict(), "learner": "paper"})
    with pytest.raises(ValueError, match=r"learner: \"sonql-gap\" -> \"paper\""):
        train(other, tmp_path)
