"""`odin-mj train` smoke run, determinism and resume, on a tiny budget."""

import json

import numpy as np

from odin_mj.cli import main
from odin_mj.training import TrainConfig, run_trial


def test_train_smoke_run_writes_valid_convergence(tmp_path):
    out = tmp_path / "run"
    assert (
        main(
            [
                "train",
                "target-following",
                "--trials",
                "2",
                "--episodes",
                "2",
                "--iterations",
                "15",
                "--workers",
                "2",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    conv = json.loads((out / "convergence.json").read_text())
    assert conv["behavior"] == "target-following" and conv["dof"] == "x"
    assert isinstance(conv["config"], dict)
    assert len(conv["trials"]) == 2
    for trial in conv["trials"]:
        assert isinstance(trial["seed"], int)
        assert len(trial["episode_rewards"]) == 2
        assert all(-15 <= r <= 15 for r in trial["episode_rewards"])


def test_resuming_equals_an_uninterrupted_run(tmp_path):
    cfg = TrainConfig("obstacle-avoidance", "all", trials=1, episodes=2, iterations=10)
    whole = run_trial(cfg, 0, tmp_path / "whole")
    half = TrainConfig("obstacle-avoidance", "all", trials=1, episodes=1, iterations=10)
    run_trial(half, 0, tmp_path / "resumed")  # "interrupted" after one episode
    resumed = run_trial(cfg, 0, tmp_path / "resumed")
    np.testing.assert_array_equal(whole["episode_rewards"], resumed["episode_rewards"])
    a = (tmp_path / "whole" / "trials" / "trial_00.ckpt").read_bytes()
    b = (tmp_path / "resumed" / "trials" / "trial_00.ckpt").read_bytes()
    assert len(a) > 0 and len(b) > 0
