"""The slow tier: the documented results, rerun (`pytest -m slow`, or scripts/run_slow.sh).

Deselected by default (pyproject.toml's addopts `-m 'not slow'`). About 5 minutes on the
2-core machine: four 600 s missions (~5 s each), two short Fig. 11 training runs (2 trials x
5 episodes x 1000 iterations, ~1.5 min each with 2 workers) and a one-hour soak (~10 s).

References, all from the repository's renders (the README's Results quote them rounded):
- default path, hybrid, seed 0: renders/mission/metrics.json (README "Results");
- holdout path, hybrid, seed 0: renders/compare/holdout.json, runs.hybrid[0];
- Fig. 11 (renders/learning/fig11/fig11.json, README "Results"): the 32-32 learner (sonql-gap)
  has 12 of 13 trials >= 900 in every episode from the 5th on (episode 5: 12 of 13, the lowest
  893); the default learner (sonql-sat, renders/learning/fig11-sat-s0) is rerun against its
  documented rewards.

Tolerances: each RMSE within 0.01 m + 10 % of its reference, the target visible >= 99 % of
the time, no collision, min clearance within 0.15 m of its reference and never inside Table
I's 1.6 m danger distance. The mission is deterministic (these figures reproduce bit for bit
today); the tolerances leave room for benign numerical changes, not for a behavior change.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
RENDERS = REPO / "renders"
SHIPPED = ("default", "holdout", "walls", "walls-holdout")

pytestmark = pytest.mark.slow


def _reference(path: str) -> dict:
    """{rmse: {x, y, z}, visible, collisions, min_clearance} of the documented hybrid run."""
    if path == "default":
        m = json.loads((RENDERS / "mission" / "metrics.json").read_text())
        assert (m["coordinator"], m["seconds"], m["seed"]) == ("hybrid", 600.0, 0)
        return {
            "rmse": m["tracking_rmse_m"],
            "visible": m["target_visible_fraction"],
            "collisions": m["collisions"],
            "min_clearance": m["min_clearance_m"],
        }
    c = json.loads((RENDERS / "compare" / f"{path}.json").read_text())
    assert c["seconds"] == 600.0
    run = c["runs"]["hybrid"][0]  # seed 0
    return {
        "rmse": {k: run[f"tracking_rmse_{k}"] for k in "xyz"},
        "visible": run["target_visible_fraction"],
        "collisions": run["collisions"],
        "min_clearance": run["min_clearance_m"],
    }


@pytest.fixture(scope="module")
def missions() -> dict:
    """The 600 s hybrid mission, seed 0, shipped weights, on every shipped path (once)."""
    from odin_mj.apps.mission import run_mission

    return {
        p: run_mission(600.0, "hybrid", 0, p, out=None, video=False, progress=False)
        for p in SHIPPED
    }


@pytest.mark.parametrize("path", ["default", "holdout"])
def test_mission_matches_the_documented_figures(missions, path):
    m, ref = missions[path], _reference(path)
    assert m["collisions"] == 0 == ref["collisions"]
    assert m["target_visible_fraction"] >= 0.99
    for k in "xyz":
        tol = 0.01 + 0.1 * ref["rmse"][k]
        assert m["tracking_rmse_m"][k] == pytest.approx(ref["rmse"][k], abs=tol), k
    assert m["min_clearance_m"] == pytest.approx(ref["min_clearance"], abs=0.15)
    assert m["min_clearance_m"] > 1.6  # Table I's danger distance


@pytest.mark.parametrize("path", SHIPPED)
def test_no_collision_with_the_shipped_weights(missions, path):
    m = missions[path]
    assert m["collisions"] == 0
    assert m["min_clearance_m"] > 0.0
    assert m["target_visible_fraction"] >= 0.99  # README: visible 1.00 on every shipped path


def _short_fig11(tmp_path: Path, learner: str) -> list[list[float]]:
    """Fig. 11's first two trials (the seeds of the documented 13-trial runs), 5 episodes."""
    from odin_mj.cli import main

    out = tmp_path / learner
    argv = ["train", "target-following", "--dof", "x", "--trials", "2", "--episodes", "5"]
    assert main([*argv, "--learner", learner, "--workers", "2", "--out", str(out)]) == 0
    conv = json.loads((out / "convergence.json").read_text())
    # And the figures command draws Fig. 11 from it.
    assert main(["figures", "--run", str(out), "--out", str(tmp_path / f"figs-{learner}")]) == 0
    assert (tmp_path / f"figs-{learner}" / "fig11.png").stat().st_size > 0
    rewards = [t["episode_rewards"] for t in conv["trials"]]
    assert len(rewards) == 2 and all(len(r) == 5 for r in rewards)
    return rewards


def test_short_fig11_training_with_the_32_32_network_reaches_900_by_episode_5(tmp_path):
    """sonql-gap (renders/learning/fig11: 12/13 trials >= 900 from episode 5): its first two
    trials are >= 900 at episode 5."""
    rewards = _short_fig11(tmp_path, "sonql-gap")
    assert all(r[4] >= 900 for r in rewards), rewards


def test_short_fig11_training_with_the_default_learner_reproduces_its_documented_run(tmp_path):
    """The default learner, sonql-sat on Table II's 4-2 network (renders/learning/fig11-sat-s0:
    12/13 trials >= 900 from episode 5, episode-10 mean 969): its first two trials' first five
    episodes, reward for reward (training is deterministic; the documented trial 1 is the one
    that learns late)."""
    documented_run = RENDERS / "learning" / "fig11-sat-s0" / "convergence.json"
    documented = json.loads(documented_run.read_text())
    assert documented["config"]["nql"]["hidden"] == [4, 2]
    expected = [t["episode_rewards"][:5] for t in documented["trials"][:2]]
    assert _short_fig11(tmp_path, "sonql-sat") == expected


def test_one_hour_soak():
    from odin_mj.apps.soak import run_soak

    report = run_soak(1.0, seed=0, progress=False)
    assert report["ok"], report
    assert report["nan_count"] == 0 and report["mujoco_warnings"] == 0
    assert report["thruster_fault_switches"] > 0 and report["sonar_dropout_switches"] > 0
    assert report["frames_rendered"] > 0 and report["sonar_scans"] == 3600
    # Memory does not creep over the hour (the start includes the renderer's warm-up).
    assert report["rss_end_mb"] - report["rss_start_mb"] < 100
