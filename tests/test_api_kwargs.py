"""The Python front doors check their keyword arguments with one set of rules
(``odin_mj.sim.limits``): a wrong type raises ``TypeError`` (a str "5" or a float 2.7 where an
integer is expected, a bool where a number is), a bad value ``ValueError`` (NaN, an infinity,
a negative count, a size above its cap); nothing is coerced, and the error comes at once,
before an environment, a learner or a mission is built. Valid calls, numpy integers included,
still work.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from odin_mj import suite
from odin_mj.apps.mission import run_mission
from odin_mj.learning.config import NQLConfig
from odin_mj.sim import limits
from odin_mj.sim.limits import WrongType, check_bool, check_float, check_int, check_pair
from odin_mj.tasks.environment import make_task_environment
from odin_mj.tasks.pathgen import generate_paths

#: Seconds a refusal may take: building the environment it prevents takes longer.
AT_ONCE_S = 0.5

ENVIRONMENT = [
    ({"time_limit": math.nan}, ValueError, "time_limit must be > 0"),
    ({"time_limit": -1.0}, ValueError, "time_limit must be > 0"),
    ({"time_limit": 0}, ValueError, "time_limit must be > 0"),
    ({"time_limit": "5"}, TypeError, "time_limit must be a number"),
    ({"time_limit": True}, TypeError, "time_limit must be a number"),
    ({"seed": "5"}, TypeError, "seed must be an integer"),
    ({"seed": 2.7}, TypeError, "seed must be an integer"),
    ({"seed": 5.0}, TypeError, "seed must be an integer"),
    ({"seed": True}, TypeError, "seed must be an integer"),
    ({"seed": -1}, ValueError, "seed must be an integer >= 0"),
    ({"random": "0"}, TypeError, "random must be None, an integer or a numpy RandomState"),
    ({"random": 1.5}, TypeError, "random must be None"),
    ({"random": np.random.default_rng(0)}, TypeError, "random must be None"),
    ({"random": -3}, ValueError, "random must be an integer >= 0"),
    ({"environment_kwargs": [("flat_observation", True)]}, TypeError, "must be a dict"),
    ({"environment_kwargs": {"flat_observation": "yes"}}, TypeError, "flat_observation must"),
]


def _ids(cases):  # noqa: ANN001, ANN202
    return ["-".join(f"{k}={v!r}" for k, v in kwargs.items()) for kwargs, _, _ in cases]


@pytest.mark.parametrize(("kwargs", "error", "match"), ENVIRONMENT, ids=_ids(ENVIRONMENT))
def test_make_task_environment_checks_its_keywords(kwargs, error, match):
    t0 = time.perf_counter()
    with pytest.raises(error, match=match):
        make_task_environment(("odin", "follow"), **kwargs)
    assert time.perf_counter() - t0 < AT_ONCE_S


SUITE = [
    ({"task_kwargs": {"time_limit": math.nan}}, ValueError, "time_limit must be > 0"),
    ({"task_kwargs": {"random": "0"}}, TypeError, "random must be None"),
    ({"task_kwargs": {"random": 0, "seed": 2.5}}, TypeError, "seed must be an integer"),
    ({"task_kwargs": [("random", 0)]}, TypeError, "task_kwargs must be a dict"),
    ({"environment_kwargs": "flat"}, TypeError, "environment_kwargs must be a dict"),
    ({"visualize_reward": 1}, TypeError, "visualize_reward must be a bool"),
    ({"domain_name": 5}, TypeError, "domain_name must be a str"),
]


@pytest.mark.parametrize(("kwargs", "error", "match"), SUITE, ids=_ids(SUITE))
def test_suite_load_checks_its_keywords(kwargs, error, match):
    call = {"domain_name": "odin", "task_name": "follow", **kwargs}
    t0 = time.perf_counter()
    with pytest.raises(error, match=match):
        suite.load(**call)
    assert time.perf_counter() - t0 < AT_ONCE_S


def test_valid_suite_calls_still_work():
    """numpy integers are integers, an int time limit is a number, inf is no limit."""
    env = suite.load(
        "odin",
        "follow_x",
        task_kwargs={"random": np.int64(3), "time_limit": 2, "seed": np.uint32(1)},
    )
    try:
        assert env.reset().first()
    finally:
        env.close()
    env = make_task_environment(
        ("odin", "follow_x"), random=np.random.RandomState(0), time_limit=math.inf
    )
    env.close()


MISSION = [
    ({"seconds": "5"}, TypeError, "seconds must be a number"),
    ({"seconds": True}, TypeError, "seconds must be a number"),
    ({"seconds": math.nan}, ValueError, "seconds must be a finite number"),
    ({"seconds": math.inf}, ValueError, "seconds must be a finite number"),
    ({"seconds": -5.0}, ValueError, "seconds must be > 0"),
    ({"seconds": 1e300}, ValueError, r"seconds=1e\+300 is above the cap of 86400 s \(one"),
    ({"seed": 2.7}, TypeError, "seed must be an integer"),
    ({"seed": "1"}, TypeError, "seed must be an integer"),
    ({"seed": -1}, ValueError, "seed must be an integer >= 0"),
    ({"video_size": (640.0, 360)}, TypeError, r"video_size\[0\] must be an integer"),
    ({"video_size": (640, 100_000)}, ValueError, r"video_size\[1\]=100000 is above the cap"),
    ({"video_size": 640}, TypeError, "video_size must be a pair"),
    ({"video": "no"}, TypeError, "video must be a bool"),
    ({"progress": 0}, TypeError, "progress must be a bool"),
    ({"learn": None}, TypeError, "learn must be a bool"),
    ({"coordinator": 3}, TypeError, "coordinator must be a str"),
    ({"target_path": None}, TypeError, "target_path must be a str"),
    ({"config": {}}, TypeError, "config must be a MissionConfig"),
]


@pytest.mark.parametrize(("kwargs", "error", "match"), MISSION, ids=_ids(MISSION))
def test_run_mission_checks_its_keywords(kwargs, error, match, tmp_path):
    call = {"seconds": 5.0, "out": tmp_path / "out", "video": False, "progress": False, **kwargs}
    t0 = time.perf_counter()
    with pytest.raises(error, match=match):
        run_mission(**call)
    assert time.perf_counter() - t0 < AT_ONCE_S
    assert not (tmp_path / "out").exists()


LEARNER = [
    ({"n_actions": 10**9}, ValueError, r"n_actions must lie in \[3, 1001\].*above the cap"),
    ({"n_actions": "5"}, TypeError, "n_actions must be an integer"),
    ({"n_actions": 2.7}, TypeError, "n_actions must be an integer"),
    ({"n_actions": True}, TypeError, "n_actions must be an integer"),
    ({"hidden": (100_000,) * 4}, ValueError, "above the cap of 512 units"),
    ({"hidden": (8,) * 5}, ValueError, "hidden must have at most 4 layers"),
    ({"hidden": (8.0, 4)}, TypeError, "hidden must be a non-empty tuple of ints"),
    ({"replay_size": 10**9}, ValueError, "above the cap of 1000000 samples"),
    ({"replay_batch": 10**6}, ValueError, "above the cap of 1024 samples"),
    ({"updates_per_step": 10**4}, ValueError, "above the cap of 64 minibatches"),
    ({"alpha": "0.1"}, TypeError, "alpha must be a finite number"),
    ({"alpha": True}, TypeError, "alpha must be a finite number"),
    ({"alpha": math.nan}, ValueError, "alpha must be a finite number"),
]


@pytest.mark.parametrize(("kwargs", "error", "match"), LEARNER, ids=_ids(LEARNER))
def test_nqlconfig_checks_its_keywords(kwargs, error, match):
    with pytest.raises(error, match=match):
        NQLConfig(**kwargs)


def test_a_wrong_type_is_also_a_value_error():
    """The command line reports a ValueError as one line (--learner-set reaches NQLConfig)."""
    with pytest.raises(ValueError):
        NQLConfig(n_actions="5")
    assert issubclass(WrongType, TypeError) and issubclass(WrongType, ValueError)


def test_a_bad_number_is_not_a_type_error():
    for kwargs in ({"alpha": math.nan}, {"input_range": (3.0, math.inf)}, {"n_actions": 10**9}):
        with pytest.raises(ValueError) as caught:
            NQLConfig(**kwargs)
        assert not isinstance(caught.value, TypeError), kwargs


def test_valid_learner_values_still_work():
    """numpy's numbers are numbers (stored as Python's, so the config stays JSON); an int
    where a float is expected is fine; the caps themselves are allowed."""
    cfg = NQLConfig(n_actions=np.int64(21), alpha=1, hidden=(np.int32(512),) * 4, replay_size=10**6)
    assert cfg.hidden == (512, 512, 512, 512) and type(cfg.hidden[0]) is int
    assert type(cfg.to_dict()["n_actions"]) is int
    assert NQLConfig.from_dict(cfg.to_dict()) == cfg


def test_path_counts_are_checked_before_the_first_path():
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="above the cap of 1000 paths"):
        generate_paths(10**9, 0)
    with pytest.raises(TypeError, match="must be an integer"):
        generate_paths("5", 0)
    assert time.perf_counter() - t0 < AT_ONCE_S


#: The rules a wrapper calls (the Gymnasium environment's discrete_actions, its episode length
#: and its frame size): what each value gives.
RULES = [
    (lambda v: check_int("discrete_actions", v, 2, limits.ACTION_LEVELS), "5", TypeError),
    (lambda v: check_int("discrete_actions", v, 2, limits.ACTION_LEVELS), 2.7, TypeError),
    (lambda v: check_int("discrete_actions", v, 2, limits.ACTION_LEVELS), 21.0, TypeError),
    (lambda v: check_int("discrete_actions", v, 2, limits.ACTION_LEVELS), True, TypeError),
    (lambda v: check_int("discrete_actions", v, 2, limits.ACTION_LEVELS), 1, ValueError),
    (lambda v: check_int("discrete_actions", v, 2, limits.ACTION_LEVELS), 10**9, ValueError),
    (lambda v: check_int("periods_per_episode", v, 1, limits.ITERATIONS), 10**9, ValueError),
    (lambda v: check_int("render_width", v, 1, limits.VIDEO_PIXELS), 10**5, ValueError),
    (lambda v: check_float("seconds", v, 0.0, low_open=True), math.inf, ValueError),
    (lambda v: check_float("seconds", v, 0.0, low_open=True), 0, ValueError),
    (lambda v: check_float("seconds", v), "1", TypeError),
    (lambda v: check_pair("size", v, 1, limits.VIDEO_PIXELS), (1, 2, 3), TypeError),
    (lambda v: check_bool("switch", v), 1, TypeError),
]


@pytest.mark.parametrize(("rule", "value", "error"), RULES, ids=[repr(r[1]) for r in RULES])
def test_the_rules_refuse(rule, value, error):
    with pytest.raises(error):
        rule(value)


def test_the_rules_accept_and_do_not_coerce_silently():
    assert check_int("n", np.int32(21), 2, limits.ACTION_LEVELS) == 21
    assert type(check_int("n", np.int32(21), 2)) is int
    assert check_float("t", 3, 0.0) == 3.0
    assert check_float("t", np.float32(0.5), 0.0) == 0.5
    assert check_pair("size", [640, 360], 1, limits.VIDEO_PIXELS) == (640, 360)
    assert check_bool("switch", np.bool_(True)) is True
    with pytest.raises(
        ValueError, match=r"discrete_actions=1002 is above the cap of 1001 levels \("
    ):
        check_int("discrete_actions", 1002, 2, limits.ACTION_LEVELS)
