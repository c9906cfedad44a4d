"""``odin-mj train mission`` (odin_mj.apps.train_mission): its target paths
(odin_mj.apps.mission_paths), a short run and its resume."""

import numpy as np
import pytest

from odin_mj.apps import mission_paths
from odin_mj.apps.train import run_trial
from odin_mj.apps.trial import TrainConfig
from odin_mj.learning.checkpoint import read_checkpoint
from odin_mj.tasks.pathgen import generate_path


def _cfg(**kw) -> TrainConfig:
    base = dict(behavior="mission", dof="all", trials=1, episodes=2, iterations=15)
    return TrainConfig(**{**base, **kw})


def _path(cfg: TrainConfig, trial: int, episode: int):
    return mission_paths.episode_path(cfg.mission_path, cfg.path_seed, trial, episode)


@pytest.mark.parametrize("seed", [-3, 1, 2026, 1.5, True, "7"])
def test_random_paths_refuse_bad_seeds_and_the_benchmarks_seeds(seed):
    with pytest.raises(ValueError, match="path seed"):
        mission_paths.check_path_seed(seed)
    with pytest.raises(ValueError, match="path seed"):
        _cfg(mission_path="random", path_seed=seed)


@pytest.mark.parametrize("spec", ["random:", "random:7", "default,random:x"])
def test_the_old_random_seed_spelling_says_the_new_one(spec):
    with pytest.raises(ValueError, match="--path-seed"):
        _cfg(mission_path=spec)


def test_random_needs_a_path_seed_and_a_path_seed_needs_random():
    with pytest.raises(ValueError, match="needs --path-seed"):
        _cfg(mission_path="default,random")
    with pytest.raises(ValueError, match="only a 'random' item"):
        _cfg(mission_path="default", path_seed=7)
    with pytest.raises(ValueError, match="train mission"):
        TrainConfig(behavior="target-following", path_seed=7)


def test_a_csv_named_like_random_is_a_file():
    with pytest.raises(FileNotFoundError):
        _cfg(mission_path="random-but-a-file.csv")


def test_random_paths_give_each_episode_of_each_trial_its_own_generated_path():
    cfg = _cfg(mission_path="random", path_seed=7)
    paths = {(k, e): _path(cfg, k, e).waypoints for k in (0, 1) for e in (0, 1)}
    for (k, e), waypoints in paths.items():
        np.testing.assert_array_equal(waypoints, generate_path(7, k * 10000 + e).path.waypoints)
    rows = [w.tobytes() for w in paths.values()]
    assert len(set(rows)) == 4
    default = _cfg()
    for e in (0, 1):  # a named path is the same in every episode
        np.testing.assert_array_equal(
            _path(default, 0, e).waypoints,
            _path(default, 1, 3).waypoints,
        )


def _weights(folder):
    out = {}
    for name in ("target_following", "obstacle_avoidance"):
        payload = read_checkpoint(folder / f"{name}.ckpt")
        for dof, learner in payload["learners"].items():
            for i, array in enumerate(learner["network"]):
                out[(name, dof, i)] = np.asarray(array)
    return out


def test_random_path_training_runs_and_resumes_to_the_same_weights(tmp_path):
    cfg = _cfg(mission_path="random", path_seed=7)
    straight = run_trial(cfg, 0, tmp_path / "straight")
    assert len(straight["episode_rewards"]) == 2
    assert set(straight["episode_rewards_by_behavior"][0]) == {
        "target-following",
        "obstacle-avoidance",
    }
    run_trial(_cfg(mission_path="random", path_seed=7, episodes=1), 0, tmp_path / "resumed")
    resumed = run_trial(cfg, 0, tmp_path / "resumed")
    assert resumed == straight
    a = _weights(tmp_path / "straight" / "trials" / "trial_00")
    b = _weights(tmp_path / "resumed" / "trials" / "trial_00")
    assert a.keys() == b.keys() and a
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=str(key))


def test_a_list_of_paths_is_cycled_episode_by_episode():
    from odin_mj.tasks.paths import load_shipped_path, training_path

    cfg = _cfg(mission_path="default, train-x,train-z")
    expected = [
        load_shipped_path("default"),
        training_path("x"),
        training_path("z"),
    ]
    for episode in range(7):
        np.testing.assert_array_equal(
            _path(cfg, 2, episode).waypoints,
            expected[episode % 3].waypoints,
        )


def test_a_random_item_in_a_cycle_draws_its_episodes_path():
    cfg = _cfg(mission_path="train-y,random", path_seed=7)
    np.testing.assert_array_equal(
        _path(cfg, 1, 3).waypoints,
        generate_path(7, 10003).path.waypoints,
    )
    np.testing.assert_array_equal(
        _path(cfg, 1, 2).waypoints,
        _path(cfg, 0, 0).waypoints,
    )


@pytest.mark.parametrize(
    "spec, error",
    [
        ("default,,train-x", ValueError),
        ("default,random:7", ValueError),
        ("default,random", ValueError),
        ("default,nowhere.csv", FileNotFoundError),
        ("train-w", FileNotFoundError),
    ],
)
def test_a_bad_item_in_a_path_list_fails_before_training(spec, error):
    with pytest.raises(error):
        _cfg(mission_path=spec)
