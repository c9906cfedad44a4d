"""Signals end parallel work: SIGTERM and SIGINT end `odin-mj benchmark` with its worker
processes at once (not when the missions in flight finish), with one stderr line and status
143 or 130, and no file claiming a finished benchmark; a training killed (SIGKILL) mid-way
resumes to the very checkpoints and numbers of an uninterrupted run. A Ray address is checked
at the door, and a Ray cluster that does not answer is an error, not a wait without end."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from odin_mj.apps.train import train
from odin_mj.apps.trial import TrainConfig
from odin_mj.cli import main

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")


def _group(pgid: int) -> dict[int, str]:
    """pid -> command line of every live process of process group `pgid`."""
    found = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            cmdline = (stat.parent / "cmdline").read_bytes()
        except (OSError, IndexError):
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":  # a zombie is already gone
            found[int(stat.parent.name)] = cmdline.replace(b"\0", b" ").decode()
    return found


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_ends_the_benchmark_and_its_workers_at_once(tmp_path, sig):
    out = tmp_path / "bench"
    cmd = [sys.executable, "-m", "odin_mj.cli", "benchmark", "--paths", "random:2"]
    cmd += ["--seconds", "3000", "--workers", "2", "--no-progress", "--out", str(out)]
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group: every process it starts is in it
        # A shell without job control starts background jobs with SIGINT ignored: give the
        # child a terminal's SIGINT (Python's KeyboardInterrupt) as test_soak does.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 60
        workers: list[int] = []
        while time.monotonic() < deadline and len(workers) < 2:
            time.sleep(0.25)
            workers = [k for k, c in _group(proc.pid).items() if "spawn_main" in c]
        assert len(workers) >= 2, _group(proc.pid)
        time.sleep(3.0)  # into their missions
        t0 = time.monotonic()
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=5)
        elapsed = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 128 + sig, err
    assert elapsed <= 5.0
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines == [f"odin-mj benchmark: interrupted ({sig.name}); no finished outputs written"]
    assert not (out / "benchmark.json").exists()
    # Nothing of it is left running (multiprocessing's resource tracker exits about 1 s after).
    deadline = time.monotonic() + 5
    left = _group(proc.pid)
    while left and time.monotonic() < deadline:
        time.sleep(0.2)
        left = _group(proc.pid)
    for k in left:  # do not leave them behind even if the test fails
        os.kill(k, signal.SIGKILL)
    assert not left, left


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_training_killed_mid_way_resumes_bitwise_to_the_uninterrupted_run(tmp_path, sig):
    """Killed after its first checkpoint (SIGKILL: no clean-up at all, its folder's lock file
    left behind; SIGTERM: the command line's exit 143), the run resumes to the checkpoint
    bytes and convergence numbers of a run never stopped."""
    cfg = TrainConfig("obstacle-avoidance", "all", trials=1, episodes=3, iterations=15)
    whole = train(cfg, tmp_path / "whole")
    cut = tmp_path / "cut"
    cmd = [sys.executable, "-m", "odin_mj.cli", "train", "obstacle-avoidance", "--dof", "all"]
    cmd += ["--trials", "1", "--episodes", "3", "--iterations", "15", "--workers", "1"]
    proc = subprocess.Popen(
        [*cmd, "--out", str(cut)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 120
        first = cut / "trials" / "trial_00.ckpt"
        while not first.exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
        assert first.exists(), "the run wrote no checkpoint"
    finally:
        os.killpg(proc.pid, sig)  # mid-way
        proc.wait()
    assert proc.returncode in (-sig, 128 + sig)
    assert not (cut / "convergence.json").exists()  # cut before the run had finished
    resumed = train(cfg, cut)
    for k in range(cfg.trials):
        name = f"trials/trial_{k:02d}.ckpt"
        a, b = (tmp_path / "whole" / name).read_bytes(), (cut / name).read_bytes()
        assert a == b, name  # the weights files are byte-for-byte repeatable
    for a, b in zip(whole["trials"], resumed["trials"], strict=True):
        assert a["seed"] == b["seed"]
        np.testing.assert_array_equal(a["episode_rewards"], b["episode_rewards"])
    on_disk = json.loads((cut / "convergence.json").read_text())
    assert (
        on_disk["trials"]
        == json.loads((tmp_path / "whole" / "convergence.json").read_text())["trials"]
    )


TRAIN_RAY = ["train", "obstacle-avoidance", "--dof", "all", "--trials", "1", "--episodes", "1"]


@pytest.mark.parametrize(
    ("env", "option", "says"),
    [
        ("http://head:6379", None, "RAY_ADDRESS='http://head:6379' is not a Ray address"),
        ("head", None, "RAY_ADDRESS='head' is not a Ray address"),
        (None, "ray://head:70000", "--address='ray://head:70000' is not a Ray address"),
    ],
)
def test_a_malformed_ray_address_is_one_line(tmp_path, monkeypatch, capsys, env, option, says):
    pytest.importorskip("ray", reason="the Ray backend is optional: pip install 'odin-mj[ray]'")
    if env is None:
        monkeypatch.delenv("RAY_ADDRESS", raising=False)
    else:
        monkeypatch.setenv("RAY_ADDRESS", env)
    argv = [*TRAIN_RAY, "--backend", "ray", "--out", str(tmp_path / "run")]
    rc = main(argv + ([] if option is None else ["--address", option]))
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert rc == 2 and len(lines) == 1, lines
    assert says in lines[0] and "auto, local, HOST:PORT or ray://HOST:PORT" in lines[0]
    assert "Traceback" not in lines[0] and not (tmp_path / "run").exists()


def test_a_ray_cluster_that_refuses_is_an_error_at_once(tmp_path, monkeypatch, capsys):
    pytest.importorskip("ray", reason="the Ray backend is optional: pip install 'odin-mj[ray]'")
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    argv = [*TRAIN_RAY, "--backend", "ray", "--address", f"127.0.0.1:{port}"]
    rc = main([*argv, "--out", str(tmp_path / "run")])
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert rc == 2 and len(lines) == 1, lines
    assert f"Ray cluster at 127.0.0.1:{port} does not answer" in lines[0]
    assert time.monotonic() - t0 < 10


SILENT = """import socket, sys, time
from odin_mj.apps.backends import RayBackend
srv = socket.socket(); srv.bind(("127.0.0.1", 0)); srv.listen(8)  # accepts, never speaks
t0 = time.monotonic()
try:
    list(RayBackend(f"127.0.0.1:{srv.getsockname()[1]}", connect_timeout_s=2).run([], 1, print))
except ConnectionError as exc:
    print(f"{time.monotonic() - t0:.1f} {exc}")
"""


def test_a_silent_ray_cluster_is_an_error_after_the_stated_time():
    """The port answers but no Ray does: ``ray.init`` would wait for minutes. In its own
    process, as the abandoned connection attempt goes on in the background until it exits."""
    pytest.importorskip("ray", reason="the Ray backend is optional: pip install 'odin-mj[ray]'")
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    t0 = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-c", SILENT], capture_output=True, text=True, timeout=60, env=env
    )
    assert time.monotonic() - t0 < 30, "the process did not end soon after the error"
    waited, _, said = done.stdout.strip().partition(" ")
    assert 2.0 <= float(waited) < 10, done.stdout + done.stderr
    assert said.endswith("did not finish connecting within 2 s"), said
