"""Every reader of a user's file, fuzzed: random bytes and mutations of valid files end in the
reader's documented error or in a valid result, never in another exception or a hang.

The readers: target path CSVs (``TargetPath.from_csv``: ValueError), checkpoints
(``read_checkpoint`` and a behavior's ``load``: WeightsError), a run folder's JSON
(``read_spec``, ``resume_conflict``, ``read_convergence``, ``read_trace``: ValueError) and the
``--learner-set`` option's parser (``key_json_value``: argparse.ArgumentTypeError). The
mutations of a checkpoint are bit flips and truncations of the file (which its checksum
catches), the same of its archive with the checksum redone (which the archive's and the NPY
headers' checks catch), members declared larger or smaller than they are, and payload trees
with one value replaced (which the behavior's schema checks catch).

Budget: ``max_examples=50`` a test, no deadline (the first examples pay for imports); the
file runs in about 6 s.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from odin_mj.apps.figures import read_convergence, read_trace
from odin_mj.apps.trial import SPEC_FILE, TrainConfig, read_spec, resume_conflict, write_spec
from odin_mj.behavior.behaviors import ObstacleAvoidanceBehavior
from odin_mj.cli.options import key_json_value
from odin_mj.learning.checkpoint import MAGIC, WeightsError, read_checkpoint, write_checkpoint
from odin_mj.learning.config import NQLConfig
from odin_mj.tasks.paths import TargetPath

FUZZ = settings(
    max_examples=50,
    derandomize=True,  # the same examples on every run: the default suite does not flake
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
GOOD_CSV = b"t,x,y,z\n0,0,2,-4\n60,0,6,-4\n120,0,2,-4\n"
HEAD = len(MAGIC) + 65  # the magic line and the SHA-256 line

#: Any JSON value, small.
JSON = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=6),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=8,
)


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory) -> bytes:
    """A small valid behavior checkpoint's bytes (one hidden layer of 3 units, 8 KB)."""
    config = dataclasses.replace(NQLConfig.paper("obstacle_avoidance"), hidden=(3,))
    path = tmp_path_factory.mktemp("ckpt") / "oa.ckpt"
    ObstacleAvoidanceBehavior(config, seed=0).save(path, include_replay=False)
    return path.read_bytes()


def _file(tmp: Path, data: bytes, name: str = "f") -> Path:
    path = tmp / name
    path.write_bytes(data)
    return path


def _resigned(body: bytes) -> bytes:
    """A checkpoint of archive ``body`` with a valid checksum."""
    return MAGIC + hashlib.sha256(body).hexdigest().encode() + b"\n" + body


def _flip(data: bytes, bits: list[int]) -> bytes:
    out = bytearray(data)
    for bit in bits:
        out[(bit // 8) % len(out)] ^= 1 << (bit % 8)
    return bytes(out)


def _read_checkpoint_or_error(path: Path) -> None:
    try:
        assert isinstance(read_checkpoint(path), dict)
    except WeightsError:
        pass


def _load_or_error(path: Path) -> None:
    try:
        behavior, meta = ObstacleAvoidanceBehavior.load(path)
        assert isinstance(meta, dict) and behavior.dofs
    except WeightsError:
        pass


def test_the_files_mutated_below_are_valid(ckpt, tmp_path):
    """Unmutated, each file the tests below damage reads as valid (so a mutation that changes
    nothing that matters may end in a valid result)."""
    behavior, _ = ObstacleAvoidanceBehavior.load(_file(tmp_path, ckpt))
    assert behavior.dofs == (0, 1, 2)
    assert TargetPath.from_csv(_file(tmp_path, GOOD_CSV, "p.csv")).period == 120.0
    write_spec(tmp_path / SPEC_FILE, TrainConfig(trials=1, episodes=1))
    assert read_spec(tmp_path / SPEC_FILE)["spec"]["trials"] == 1
    assert key_json_value("hidden=[4, 2]") == ("hidden", [4, 2])


# --- target path CSVs -----------------------------------------------------------------------
def _path_or_error(path: Path) -> None:
    try:
        assert TargetPath.from_csv(path).period > 0
    except ValueError:
        pass


@FUZZ
@given(data=st.binary(max_size=400))
def test_path_csv_random_bytes(data, tmp_path):
    _path_or_error(_file(tmp_path, data, "p.csv"))


@FUZZ
@given(
    cut=st.integers(0, len(GOOD_CSV)), bits=st.lists(st.integers(0, 8 * len(GOOD_CSV)), max_size=4)
)
def test_path_csv_mutations(cut, bits, tmp_path):
    _path_or_error(_file(tmp_path, _flip(GOOD_CSV, bits)[:cut], "p.csv"))


# --- checkpoints ----------------------------------------------------------------------------
@FUZZ
@given(data=st.binary(max_size=300), magic=st.booleans())
def test_checkpoint_random_bytes(data, magic, tmp_path):
    _read_checkpoint_or_error(_file(tmp_path, (MAGIC if magic else b"") + data))


@FUZZ
@given(bits=st.lists(st.integers(min_value=0), min_size=1, max_size=8), cut=st.integers(0, 1))
def test_checkpoint_file_bit_flips_and_truncation(ckpt, bits, cut, tmp_path):
    mutated = _flip(ckpt, bits)
    if cut:
        mutated = mutated[: bits[0] % len(mutated)]
    _load_or_error(_file(tmp_path, mutated))


@FUZZ
@given(bits=st.lists(st.integers(min_value=0), min_size=1, max_size=8), cut=st.integers(0, 2))
def test_checkpoint_archive_mutations_with_a_valid_checksum(ckpt, bits, cut, tmp_path):
    """The checksum redone, so the archive's own checks are what must catch the damage."""
    body = _flip(ckpt[HEAD:], bits)
    if cut == 1:
        body = body[: bits[0] % len(body)]
    elif cut == 2:  # a flip at the end: the central directory and its sizes
        body = _flip(ckpt[HEAD:], [len(body) * 8 - 1 - b % 800 for b in bits])
    _load_or_error(_file(tmp_path, _resigned(body)))


def _central_entries(body: bytes):  # noqa: ANN202
    """(offset of the central directory entry, offset of the local header) of each member,
    read from the end-of-central-directory record (the archive has no comment)."""
    count, _, start = struct.unpack_from("<HII", body, len(body) - 12)
    pos = start
    for _ in range(count):
        name_len, extra_len, comment_len = struct.unpack_from("<HHH", body, pos + 28)
        yield pos, struct.unpack_from("<I", body, pos + 42)[0]
        pos += 46 + name_len + extra_len + comment_len


@FUZZ
@given(member=st.integers(min_value=0), size=st.integers(0, 2**32 - 2), both=st.booleans())
def test_checkpoint_member_size_changes(ckpt, member, size, both, tmp_path):
    """A member declared to hold ``size`` bytes (uncompressed, and with ``both`` compressed
    too) in the central directory and its local header, the checksum agreeing."""
    body = bytearray(ckpt[HEAD:])
    entries = list(_central_entries(bytes(body)))
    central, local = entries[member % len(entries)]
    packed = struct.pack("<I", size)
    body[central + 24 : central + 28] = packed
    body[local + 22 : local + 26] = packed
    if both:
        body[central + 20 : central + 24] = packed
        body[local + 18 : local + 22] = packed
    _load_or_error(_file(tmp_path, _resigned(bytes(body))))


def _slots(tree, where=()):  # noqa: ANN001, ANN202
    """Every (path) in a payload tree: dict keys and list indices."""
    items = (
        tree.items()
        if isinstance(tree, dict)
        else enumerate(tree)
        if isinstance(tree, list)
        else ()
    )
    for key, value in items:
        yield (*where, key)
        yield from _slots(value, (*where, key))


ARRAYS = st.tuples(
    st.sampled_from(
        [
            (np.float64, 1e300),
            (np.float64, np.nan),
            (np.float32, 1.0),
            (np.int64, 7),
            (np.bool_, True),
        ]
    ),
    st.lists(st.integers(0, 4), max_size=3),
).map(lambda kind: np.full(kind[1], kind[0][1], dtype=kind[0][0]))


@FUZZ
@given(slot=st.integers(min_value=0), value=JSON | ARRAYS, drop=st.booleans())
def test_checkpoint_payload_mutations(ckpt, slot, value, drop, tmp_path):
    """One value of a valid payload replaced by any JSON value or array (or removed), the
    file rewritten by ``write_checkpoint``: the behavior's schema must catch the change."""
    path = _file(tmp_path, ckpt)
    payload = read_checkpoint(path)
    slots = list(_slots(payload))
    *parents, last = slots[slot % len(slots)]
    holder = payload
    for key in parents:
        holder = holder[key]
    if drop and isinstance(holder, dict):
        del holder[last]
    else:
        holder[last] = value
    write_checkpoint(path, payload)
    _load_or_error(path)


# --- a run folder's JSON --------------------------------------------------------------------
def _run_readers(run: Path) -> None:
    """Each run-folder reader on ``run``: a valid result or ValueError (FileNotFoundError
    where the reader says there is no file)."""
    for reader in (
        lambda: read_spec(run / SPEC_FILE),
        lambda: resume_conflict(run, TrainConfig(trials=1, episodes=1)),
        lambda: read_convergence(run),
        lambda: read_trace(run / "convergence.json"),
    ):
        try:
            reader()
        except (ValueError, FileNotFoundError):
            pass


@FUZZ
@given(data=st.binary(max_size=300), name=st.sampled_from([SPEC_FILE, "convergence.json"]))
def test_run_folder_random_bytes(data, name, tmp_path):
    run = tmp_path / "run"
    run.mkdir(exist_ok=True)
    for old in run.iterdir():
        old.unlink()
    _file(run, data, name)
    _run_readers(run)


@FUZZ
@given(
    value=JSON,
    key=st.sampled_from(["", "spec", "fingerprinted", "train_config", "trials", "config"]),
)
def test_run_folder_json_of_any_shape(value, key, tmp_path):
    """A valid spec.json and convergence.json with one entry (or the whole file) replaced."""
    run = tmp_path / "run"
    run.mkdir(exist_ok=True)
    write_spec(run / SPEC_FILE, TrainConfig(trials=1, episodes=1))
    spec = json.loads((run / SPEC_FILE).read_text())
    conv = {
        "behavior": "target-following",
        "dof": "x",
        "config": {"learner": "sonql-own", "trials": 1},
        "train_config": TrainConfig(trials=1, episodes=1).to_dict(),
        "trials": [{"seed": 1, "episode_rewards": [1.0]}],
        "rows": [[0, 1, 2, 3, 4]],
    }
    for name, content in ((SPEC_FILE, spec), ("convergence.json", conv)):
        if not key:
            content = value
        elif key in content:
            content[key] = value
        (run / name).write_text(json.dumps(content))
    _run_readers(run)


# --- the --learner-set option -----------------------------------------------------------------
@FUZZ
@given(
    text=st.text(max_size=40)
    | st.builds(lambda k, v: f"{k}={json.dumps(v)}", st.text(max_size=8), JSON)
)
def test_learner_set_parser(text):
    try:
        key, value = key_json_value(text)
    except argparse.ArgumentTypeError:
        return
    assert key.isidentifier() and text.startswith(f"{key}=")
    assert json.dumps(value) is not None  # a JSON value, as the config's fields take
