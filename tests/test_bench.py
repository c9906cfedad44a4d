"""`odin-mj bench --json --quick` runs every measurement and prints one JSON object."""

import json

from odin_mj.cli import main

KEYS = {
    "physics_overhead_ratio",
    "camera_fps",
    "train_iterations_per_s",
    "closed_loop_cost_ratio",
    "detector_ms_per_frame",
    "train_share_physics",
    "train_share_rendering",
    "train_share_detection",
    "train_share_learning",
    "train_floor_iterations_per_s",
    "train_fraction_of_floor",
    "train_floor_ms",
    "train_floor_physics_apart_ms",
    "train_floor_frame_apart_ms",
    "fig11_wall_s_at_floor",
    "fig11_wall_s_at_rate",
    "train_goal_iterations_per_s",
}


def test_bench_json_has_the_documented_keys(capsys):
    assert main(["bench", "--json", "--quick"]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert KEYS <= set(result)
    for key in KEYS:
        assert result[key] > 0, key


def test_fig11_bounds_follow_the_pools_schedule():
    from odin_mj.apps.bench import _fig11_bounds

    out = _fig11_bounds(rate=100.0, floor_s=0.002)
    # 13 trials on 2 workers: 7 trials' 10 x 1000 periods in a row on the busier worker.
    assert out["fig11_wall_s_at_rate"] == 700.0
    assert out["fig11_wall_s_at_floor"] == 140.0
    assert abs(out["train_goal_iterations_per_s"] - 130000 / 360) < 1e-9
    assert abs(out["train_goal_python_ms"] - (1e3 * 360 / 130000 - 2.0)) < 1e-9
