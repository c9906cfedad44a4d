"""`odin-mj benchmark` and `odin-mj paths`: paths, summary, outputs, CLI errors."""

from __future__ import annotations

import json

import pytest

from odin_mj.apps.benchmark import (
    REPORTING_PATH_SEED,
    TUNING_PATH_SEED,
    resolve_paths,
    run_benchmark,
    summarise,
)
from odin_mj.cli import main


def _run(coordinator: str, path: str, seed: int, visible: float, **kw) -> dict:  # noqa: ANN003
    base = {
        "coordinator": coordinator,
        "path": path,
        "seed": seed,
        "target_visible_fraction": visible,
        "collisions": 0,
        "min_clearance_m": 2.0,
        "mean_jerk": 0.3,
        "path_length_m": 50.0,
        "wall_time_s": 1.0,
        **{f"rmse_{k}": 0.1 for k in "xyz"},
        **{f"rmse_free_{k}": 0.1 for k in "xyz"},
    }
    base.update(kw)
    return base


def test_the_tuning_and_reporting_sets_are_apart():
    assert TUNING_PATH_SEED != REPORTING_PATH_SEED


def test_summary_per_coordinator():
    runs = [
        _run("a", "p1", 0, 1.0),
        _run("a", "p1", 1, 0.9, collisions=2, min_clearance_m=0.5),
        _run("a", "p2", 0, 0.3, rmse_free_x=None),
        _run("a", "p2", 1, 0.5),
        _run("b", "p1", 0, 1.0),
    ]
    s = summarise(runs, ["a", "b"])
    a = s["a"]
    assert a["runs"] == 4 and a["visible_mean"] == pytest.approx(0.675)
    assert a["worst_path"] == "p2" and a["visible_worst_path"] == pytest.approx(0.4)
    assert a["runs_kept"] == 1  # >= 95 % of the time: only the first run
    assert a["collisions"] == 2 and a["runs_with_collisions"] == 1
    assert a["min_clearance_worst_m"] == 0.5
    assert a["rmse_free_x"] == pytest.approx(0.1)  # a run without free water is left out
    assert s["b"]["runs"] == 1 and s["b"]["visible_per_path"] == {"p1": 1.0}


def test_paths_resolve_to_shipped_names_csvs_and_random_files(tmp_path):
    resolved = resolve_paths(["default", "random:2"], 1, tmp_path)
    assert resolved[0] == ("default", "default")
    assert [label for label, _ in resolved[1:]] == ["random-s1-000", "random-s1-001"]
    assert (tmp_path / "paths" / "paths.png").is_file()
    csv = resolved[1][1]
    assert resolve_paths([csv], 1, None) == [("random-s1-000", csv)]
    for bad, match in (
        (["random:x"], "random:N"),
        (["random:0"], ">= 1"),
        (["default", "default"], "distinct"),
        ([str(tmp_path / "missing.csv")], "not found"),
    ):
        with pytest.raises((ValueError, FileNotFoundError), match=match):
            resolve_paths(bad, 1, tmp_path)


def test_a_small_benchmark_writes_its_outputs(tmp_path):
    out = tmp_path / "bench"
    result = run_benchmark(
        ["default"],
        ["hybrid", "hybrid-paper:-reacquire-target"],
        seeds=1,
        seconds=3.0,
        workers=1,
        out=out,
        progress=False,
    )
    assert result["missions"] == 2
    assert {r["coordinator"] for r in result["runs"]} == {
        "hybrid",
        "hybrid-paper:-reacquire-target",
    }
    saved = json.loads((out / "benchmark.json").read_text())
    assert saved["summary"]["hybrid"]["runs"] == 1 and saved["wall_time_s"] > 0
    table = (out / "benchmark.md").read_text()
    assert "| hybrid |" in table and "RMSE free water" in table and "wall time" in table
    assert (out / "benchmark.png").stat().st_size > 0


def test_the_spawn_pool_gives_the_same_runs(tmp_path):
    kw = dict(seeds=1, seconds=2.0, progress=False)
    inline = run_benchmark(["default"], ["hybrid", "schema"], workers=1, out=tmp_path / "a", **kw)
    pooled = run_benchmark(["default"], ["hybrid", "schema"], workers=2, out=tmp_path / "b", **kw)
    for r1, r2 in zip(inline["runs"], pooled["runs"], strict=True):
        assert r1["coordinator"] == r2["coordinator"]
        assert r1["target_visible_fraction"] == r2["target_visible_fraction"]
        assert r1["rmse_x"] == pytest.approx(r2["rmse_x"])


def test_cli_paths_writes_csvs_and_a_figure(tmp_path, capsys):
    assert main(["paths", "--random", "2", "--seed", "3", "--out", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.glob("*.csv")) == [
        "random-s3-000.csv",
        "random-s3-001.csv",
    ]
    assert (tmp_path / "paths.png").is_file() and (tmp_path / "paths.json").is_file()
    assert "wrote 2 paths" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["benchmark", "--seconds", "0.4"], "at least one behavior period"),
        (["benchmark", "--coordinators", "hybrid:bogus=1"], "unknown option"),
        (["benchmark", "--coordinators", "nope"], "unknown coordinator"),
        (["benchmark", "--paths", "random:zero"], "random:N"),
        (["mission", "--seconds", "0.4", "--no-video"], "at least one behavior period"),
    ],
)
def test_cli_errors_are_one_line(argv, message, tmp_path, capsys):
    try:
        rc = main([*argv, "--out", str(tmp_path / "o")])
    except SystemExit as exc:  # an argument refused by its type, as argparse ends a command
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and err.startswith("odin-mj ")
