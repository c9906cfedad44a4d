"""training/bitwise_ab.py's comparison: what counts as a difference and what as a listed format
change (the runs themselves take minutes and are the script's job, not the suite's)."""

import io
import json
import zipfile

import bitwise_ab  # training/bitwise_ab.py (tests/conftest.py puts training/ on sys.path)
from bitwise_ab import compare


def _ckpt(header: dict, array: bytes) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("header.json", json.dumps(header))
        z.writestr("learners/x/network/0.npy", array)
    return b"ODIN-NQL-CHECKPOINT v2\n" + b"0" * 64 + b"\n" + buf.getvalue()


def test_an_added_key_is_a_listed_format_change_not_a_difference(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for root in (a, b):
        root.mkdir()
    (a / "m.json").write_text(json.dumps({"r": [1.0], "cfg": {"alpha": 0.1}}))
    (b / "m.json").write_text(json.dumps({"r": [1.0], "cfg": {"alpha": 0.1}, "version": "x"}))
    result = compare(a, b)
    assert result["same"] == ["m.json"] and not result["differ"]
    assert result["format_changes"] == {"added": ["version"], "removed": []}


def test_a_dropped_key_differs_unless_it_is_declared_removed(tmp_path, monkeypatch):
    a, b = tmp_path / "a", tmp_path / "b"
    for root in (a, b):
        root.mkdir()
    (a / "m.json").write_text(json.dumps({"cfg": [{"alpha": 0.1, "gamma": 0.9}]}))
    (b / "m.json").write_text(json.dumps({"cfg": [{"alpha": 0.1}]}))
    assert compare(a, b)["differ"] == ["m.json"]
    monkeypatch.setattr(bitwise_ab, "REMOVED_KEYS", frozenset({"gamma"}))
    result = compare(a, b)
    assert result["same"] == ["m.json"]
    assert result["format_changes"] == {"added": [], "removed": ["cfg.[].gamma"]}


def test_a_checkpoint_is_compared_member_by_member(tmp_path, monkeypatch):
    """A weights file whose header lost a declared-removed key but whose arrays are the same
    is the same; one changed array byte is a difference."""
    monkeypatch.setattr(bitwise_ab, "REMOVED_KEYS", frozenset({"td_clip"}))
    a, b = tmp_path / "a", tmp_path / "b"
    for root in (a, b):
        root.mkdir()
    (a / "w.ckpt").write_bytes(_ckpt({"alpha": 0.1, "td_clip": None}, b"\x01\x02"))
    (b / "w.ckpt").write_bytes(_ckpt({"alpha": 0.1}, b"\x01\x02"))
    assert compare(a, b)["same"] == ["w.ckpt"]
    (b / "w.ckpt").write_bytes(_ckpt({"alpha": 0.1}, b"\x01\x03"))
    assert compare(a, b)["differ"] == ["w.ckpt"]
    (b / "w.ckpt").write_bytes(b"not an archive")
    assert compare(a, b)["differ"] == ["w.ckpt"]


def test_a_changed_type_is_a_difference(tmp_path):
    """1 and 1.0 are the same number but not the same output."""
    a, b = tmp_path / "a", tmp_path / "b"
    for root, v in ((a, 1), (b, 1.0)):
        root.mkdir()
        (root / "m.json").write_text(json.dumps({"n": v}))
    assert compare(a, b)["differ"] == ["m.json"]


def test_a_file_name_under_the_output_folder_is_compared_relative_to_it(tmp_path):
    """The benchmark records where it wrote its generated paths: under each tree's own output
    folder, so the same relative name is the same output."""
    a, b = tmp_path / "a", tmp_path / "b"
    for root in (a, b):
        root.mkdir()
        (root / "m.json").write_text(json.dumps({"path_files": {"p0": str(root / "p0.csv")}}))
    assert compare(a, b)["same"] == ["m.json"]
    (b / "m.json").write_text(json.dumps({"path_files": {"p0": str(b / "p1.csv")}}))
    assert compare(a, b)["differ"] == ["m.json"]


def test_a_tables_wall_time_caption_is_timing(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for root, wall in ((a, 31), (b, 45)):
        root.mkdir()
        (root / "t.md").write_text(
            f"| hybrid | 0.12 |\n\n4 missions, 1 workers, wall time {wall} s.\n"
        )
    assert compare(a, b)["same"] == ["t.md"]
    (b / "t.md").write_text("| hybrid | 0.13 |\n\n4 missions, 1 workers, wall time 31 s.\n")
    assert compare(a, b)["differ"] == ["t.md"]


def test_the_removed_keys_are_the_learning_cores_removed_fields():
    """What the comparison lets go is what the learning core removed after the baseline
    (``activation`` is an older checkpoint format's name, in no output of the baseline)."""
    from odin_mj.learning.config import REMOVED_FIELDS

    assert set(bitwise_ab.REMOVED_KEYS) == set(REMOVED_FIELDS) - {"activation"}
