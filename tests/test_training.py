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


def test_learner_overrides_replace_preset_fields_and_bad_ones_fail(tmp_path, capsys):
    import pytest

    from odin_mj.training import _nql_config

    cfg = TrainConfig(learner_overrides={"replay_priority": 0.0, "hidden": [8, 8]})
    nql = _nql_config(cfg)
    assert nql.replay_priority == 0.0 and nql.hidden == (8, 8)
    assert nql.optimizer == "adam"  # the rest of the sonql-wide preset is kept
    assert _nql_config(TrainConfig()).hidden == (32, 32)
    with pytest.raises(ValueError, match="unknown learner overrides"):
        TrainConfig(learner_overrides={"no_such_field": 1})
    with pytest.raises(ValueError, match="epsilon"):
        TrainConfig(learner_overrides={"epsilon": 2.0})
    # The CLI reports a bad override without a traceback, before any work.
    assert main(["train", "target-following", "--learner-set", "hiden=[4]", "--out", str(tmp_path)])
    assert "unknown learner overrides" in capsys.readouterr().err
    assert not (tmp_path / "convergence.json").exists()


def test_resume_accepts_the_same_overrides(tmp_path):
    cfg = TrainConfig(
        "obstacle-avoidance",
        "all",
        trials=1,
        episodes=1,
        iterations=5,
        learner_overrides={"hidden": [6, 4]},
    )
    from odin_mj.training import train

    first = train(cfg, tmp_path)
    again = train(cfg, tmp_path)  # JSON round trip of the overrides: the same configuration
    assert first["trials"] == again["trials"]
