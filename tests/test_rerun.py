"""`odin-mj mission --rerun FILE.rrd` (odin_mj.apps.rerun_log): the mission on one timeline,
read back with Rerun's own reader; without the ``viz`` extra, a one-line error."""

from __future__ import annotations

import collections
import datetime
import sys

import pytest

from odin_mj.apps.mission import run_mission
from odin_mj.apps.rerun_log import TIMELINE
from odin_mj.cli import main

BEHAVIORS = ("target-following", "obstacle-avoidance", "reacquire-target")  # hybrid's
PER_PERIOD = (
    "/world/vehicle",
    "/world/target",
    "/world/sonar",
    "/sonar/range",
    "/camera/image",
    "/camera/image/detection",
    "/coordinator/command",
    "/tracking/error",
    *(f"/coordinator/activation/{b}" for b in BEHAVIORS),
    *(f"/behaviors/{b}/command" for b in BEHAVIORS),
)
STATIC = ("/world", "/world/pool", "/world/paths/vehicle", "/world/paths/target")


def _read(path) -> tuple[dict[str, set], set[str]]:  # noqa: ANN001
    """Each entity's times on the simulated-time timeline, and the static entities."""
    from rerun.chunk import RrdReader

    times: dict[str, set] = collections.defaultdict(set)
    static: set[str] = set()
    for chunk in RrdReader(path).stream():
        if chunk.is_static:
            static.add(chunk.entity_path)
        elif TIMELINE in chunk.timeline_names:
            times[chunk.entity_path].update(chunk.to_record_batch().column(TIMELINE).to_pylist())
    return times, static


def test_a_short_mission_records_every_signal_on_one_timeline(tmp_path):
    pytest.importorskip("rerun", reason="rerun-sdk (the viz extra) is not installed")
    rrd = tmp_path / "rec" / "mission.rrd"
    with_rerun = run_mission(5.0, out=None, video=False, progress=False, rerun=rrd)
    without = run_mission(5.0, out=None, video=False, progress=False)
    # The recording only watches: the mission's numbers are the same without it.
    for m in (with_rerun, without):
        del m["wall_time_s"]
    assert with_rerun == without
    assert sorted(p.name for p in rrd.parent.iterdir()) == ["mission.rrd"]  # no partial left
    times, static = _read(rrd)
    periods = {datetime.timedelta(seconds=s) for s in range(1, 6)}
    for entity in PER_PERIOD:
        assert times[entity] == periods, entity
    assert set(STATIC) <= static


def test_the_cli_writes_the_recording(tmp_path, capsys):
    pytest.importorskip("rerun", reason="rerun-sdk (the viz extra) is not installed")
    rrd = tmp_path / "m.rrd"
    args = ["mission", "--seconds", "3", "--no-video", "--out", str(tmp_path / "m")]
    assert main([*args, "--rerun", str(rrd)]) == 0
    assert str(rrd) in capsys.readouterr().out
    times, _ = _read(rrd)
    assert len(times["/camera/image"]) == 3


def test_without_the_extra_the_option_fails_in_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun raises ImportError
    args = ["mission", "--seconds", "2", "--no-video", "--out", str(tmp_path / "m")]
    assert main([*args, "--rerun", str(tmp_path / "m.rrd")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install 'odin-mj[viz]'" in err
    assert not (tmp_path / "m").exists()  # ended before any work


def test_a_recording_must_be_an_rrd_file(tmp_path):
    pytest.importorskip("rerun", reason="rerun-sdk (the viz extra) is not installed")
    with pytest.raises(ValueError, match=r"\.rrd"):
        run_mission(1.0, out=None, video=False, progress=False, rerun=tmp_path / "m.json")
