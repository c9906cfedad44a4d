"""Hostile files where the program expects its own: each is refused at once, through the
command line (exit status 2, one stderr line, no traceback, within a few seconds) and through
the Python API (the documented exception type).

A row is (id, command, build, api, error): ``build(tmp)`` makes the files and returns the
folder or file the command is given; ``api(target)`` is the library call that reads it and
must raise ``error``. The command lines are the mission's (``--weights DIR`` or
``--target-path FILE``), training's (``--out DIR`` holding a run) and the figures'.
"""

from __future__ import annotations

import functools
import hashlib
import io
import os
import shutil
import threading
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from odin_mj.apps import mission
from odin_mj.apps.figures import read_convergence
from odin_mj.apps.trial import TrainConfig, resume_conflict
from odin_mj.behavior.agent import load_agent
from odin_mj.behavior.behaviors import TargetFollowingBehavior
from odin_mj.cli import main
from odin_mj.learning.checkpoint import MAGIC, WeightsError, read_checkpoint, write_checkpoint
from odin_mj.sim.files import FileRejected, read_regular
from odin_mj.tasks.paths import TargetPath

#: Seconds a case may take once the imports and the first weights are loaded (the warm-up).
FAST_S = 3.0


def _weights(damage):  # noqa: ANN001, ANN202
    """A copy of the shipped weights whose target-following file ``damage(file)`` replaced."""

    def build(tmp: Path) -> Path:
        folder = tmp / "weights"
        shutil.copytree(mission.WEIGHTS_DIR, folder)
        target = folder / mission.TARGET_WEIGHTS
        damage(target)
        return folder

    return build


def _replace(make):  # noqa: ANN001, ANN202
    """Damage that removes the file and puts ``make(path)`` in its place."""

    def damage(path: Path) -> None:
        path.unlink()
        make(path)

    return damage


def _checksummed(path: Path, body: bytes) -> None:
    """``body`` as a checkpoint file with a valid checksum (only the archive is hostile)."""
    path.write_bytes(MAGIC + hashlib.sha256(body).hexdigest().encode() + b"\n" + body)


def _declared_bomb(path: Path) -> None:
    """A stored header.json of 2 bytes whose zip entries declare 4,294,967,280 bytes."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_STORED) as archive:
        archive.writestr("header.json", b"{}")
    body = bytearray(buffer.getvalue())
    huge = (0xFFFFFFF0).to_bytes(4, "little")
    local, central = body.find(b"PK\x03\x04"), body.find(b"PK\x01\x02")
    body[local + 22 : local + 26] = huge  # the local header's uncompressed size
    body[central + 24 : central + 28] = huge  # the central directory's
    _checksummed(path, bytes(body))


def _deflated_bomb(path: Path) -> None:
    """A header.json of 256 MiB of zeros, deflated to about 250 KB."""
    _checksummed(path, _deflated_zeros())


@functools.cache
def _deflated_zeros() -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        with z.open("header.json", "w") as member:
            chunk = bytes(1 << 20)
            for _ in range(256):
                member.write(chunk)
    assert len(buffer.getvalue()) < 2_000_000
    return buffer.getvalue()


def _weights_set_to(value: float):  # noqa: ANN202
    """Target-following weights whose first network array of DOF y holds ``value``."""

    def damage(path: Path) -> None:
        payload = read_checkpoint(path)
        payload["learners"]["y"]["network"][0][0, 0] = value
        write_checkpoint(path, payload)

    return damage


def _one_dof(path: Path) -> None:
    """A training checkpoint of DOF x only (``odin-mj train target-following --dof x``)."""
    shipped, _ = TargetFollowingBehavior.load(path)
    TargetFollowingBehavior(shipped.config, seed=3, dofs=(0,)).save(path)


def _run_folder(name: str, content: str):  # noqa: ANN202
    """A run folder holding ``content`` as its file ``name``."""

    def build(tmp: Path) -> Path:
        run = tmp / "run"
        run.mkdir()
        (run / name).write_text(content)
        return run

    return build


def _special(kind: str):  # noqa: ANN202
    """A builder of ``tmp/NAME``: a symlink to /dev/zero, a FIFO or a folder."""

    def make(path: Path) -> None:
        if kind == "dev-zero":
            path.symlink_to("/dev/zero")
        elif kind == "fifo":
            os.mkfifo(path)
        else:
            path.mkdir()

    return make


def _path_file(kind: str):  # noqa: ANN202
    def build(tmp: Path) -> Path:
        path = tmp / "path.csv"
        _special(kind)(path)
        return path

    return build


def _run_with(run: Path, name: str, kind: str) -> Path:
    _special(kind)(run / name)
    return run


def _load(folder: Path):  # noqa: ANN202
    return load_agent(folder)


def _train_api(run: Path):  # noqa: ANN202
    return resume_conflict(run, TrainConfig(trials=1, episodes=1))


def _figures_api(run: Path):  # noqa: ANN202
    return read_convergence(run)


W = ("mission", _load, WeightsError)  # the mission's weights rows: command, api, error
CASES = [
    ("weights-symlink-to-dev-zero", *W[:1], _weights(_replace(_special("dev-zero"))), *W[1:]),
    ("weights-fifo", *W[:1], _weights(_replace(_special("fifo"))), *W[1:]),
    ("weights-a-folder", *W[:1], _weights(_replace(_special("folder"))), *W[1:]),
    ("weights-archive-bomb-declared", *W[:1], _weights(_declared_bomb), *W[1:]),
    ("weights-archive-bomb-deflated", *W[:1], _weights(_deflated_bomb), *W[1:]),
    ("weights-nan", *W[:1], _weights(_weights_set_to(float("nan"))), *W[1:]),
    ("weights-1e300", *W[:1], _weights(_weights_set_to(1e300)), *W[1:]),
    ("weights-one-dof-training-checkpoint", *W[:1], _weights(_one_dof), *W[1:]),
    ("path-symlink-to-dev-zero", "path", _path_file("dev-zero"), TargetPath.from_csv, ValueError),
    ("path-fifo", "path", _path_file("fifo"), TargetPath.from_csv, ValueError),
    (
        "train-convergence-a-list",
        "train",
        _run_folder("convergence.json", "[1, 2]"),
        _train_api,
        ValueError,
    ),
    (
        "train-convergence-a-string",
        "train",
        _run_folder("convergence.json", '"run"'),
        _train_api,
        ValueError,
    ),
    (
        "train-convergence-config-a-list",
        "train",
        _run_folder("convergence.json", '{"train_config": [13, 8]}'),
        _train_api,
        ValueError,
    ),
    ("train-spec-a-list", "train", _run_folder("spec.json", "[]"), _train_api, ValueError),
    (
        "train-spec-nested-deep",
        "train",
        _run_folder("spec.json", "[" * 100_000),
        _train_api,
        ValueError,
    ),
    (
        "train-convergence-fifo",
        "train",
        lambda tmp: _run_with(_run_folder("x", "")(tmp), "convergence.json", "fifo"),
        _train_api,
        ValueError,
    ),
    (
        "figures-convergence-dev-zero",
        "figures",
        lambda tmp: _run_with(_run_folder("x", "")(tmp), "convergence.json", "dev-zero"),
        _figures_api,
        ValueError,
    ),
    (
        "figures-convergence-a-number",
        "figures",
        _run_folder("convergence.json", "7"),
        _figures_api,
        ValueError,
    ),
]


def _argv(command: str, target: Path, out: Path) -> list[str]:
    if command == "mission":
        return [
            "mission",
            "--weights",
            str(target),
            "--seconds",
            "5",
            "--no-video",
            "--out",
            str(out),
        ]
    if command == "path":
        return [
            "mission",
            "--target-path",
            str(target),
            "--seconds",
            "5",
            "--no-video",
            "--out",
            str(out),
        ]
    if command == "train":
        return [
            "train",
            "target-following",
            "--trials",
            "1",
            "--episodes",
            "1",
            "--out",
            str(target),
        ]
    return ["figures", "--run", str(target), "--out", str(out)]


@pytest.fixture(scope="module", autouse=True)
def _warm_up():
    """Pay for the imports and the first weights once, not in a case."""
    from odin_mj.apps import figures, train  # noqa: F401

    load_agent()


def _bounded(call, seconds: float = 2.0):  # noqa: ANN001, ANN202
    """``call()``'s exception (or None), failing the test if it has not returned in
    ``seconds`` (a FIFO opened for reading waits for a writer: the thread stays blocked)."""
    outcome: list = []

    def target() -> None:
        try:
            call()
            outcome.append(None)
        except BaseException as exc:  # noqa: BLE001 (reported to the test)
            outcome.append(exc)

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), f"still reading after {seconds} s"
    return outcome[0]


@pytest.mark.parametrize(
    ("case", "command", "build", "api", "error"), CASES, ids=[c[0] for c in CASES]
)
def test_hostile_file_on_the_command_line(case, command, build, api, error, tmp_path, capsys):
    target = build(tmp_path)
    capsys.readouterr()
    t0 = time.perf_counter()
    try:
        rc = main(_argv(command, target, tmp_path / "out"))
    except SystemExit as exc:
        rc = exc.code
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    name = "mission" if command == "path" else command
    assert rc == 2, (rc, err)
    assert "Traceback" not in err
    assert len(lines) == 1 and lines[0].startswith(f"odin-mj {name}: error: "), err
    assert elapsed < FAST_S, f"{case} took {elapsed:.2f} s"


@pytest.mark.parametrize(
    ("case", "command", "build", "api", "error"), CASES, ids=[c[0] for c in CASES]
)
def test_hostile_file_through_the_api(case, command, build, api, error, tmp_path):
    target = build(tmp_path)
    outcome = _bounded(lambda: api(target))
    assert isinstance(outcome, error), repr(outcome)


def test_what_the_refusals_say(tmp_path):
    """The messages name what the file is and, for the one-DOF file, what is needed."""
    zero = tmp_path / "zero"
    zero.symlink_to("/dev/zero")
    with pytest.raises(WeightsError, match="is a character device, not a checkpoint file"):
        read_checkpoint(zero)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    assert "is a FIFO" in str(_bounded(lambda: read_regular(fifo, 100, "file")))
    _deflated_bomb(tmp_path / "bomb.ckpt")
    with pytest.raises(WeightsError, match="compressed .* checkpoints store members uncompressed"):
        read_checkpoint(tmp_path / "bomb.ckpt")
    folder = _weights(_one_dof)(tmp_path)
    with pytest.raises(WeightsError, match=r"weights of DOF x only .* all three DOFs x, y, z"):
        load_agent(folder)
    big = tmp_path / "big"
    big.write_bytes(bytes(101))
    with pytest.raises(FileRejected, match="101 bytes is more than"):
        read_regular(big, 100, "file")


def test_the_shipped_weights_pass_every_check():
    """What the rows break, the shipped files have: all three DOFs, finite small weights."""
    agent = load_agent()
    for behavior in agent.behaviors:
        if behavior.learnt:
            assert behavior.dofs == (0, 1, 2)
            for learner in behavior.learners.values():
                assert all(np.isfinite(w).all() and np.abs(w).max() < 100 for w in learner.params)
