"""The one task registry: the built-in declarations, the rules of registering, and a toy task
registered from outside the package that every front door then builds."""

from __future__ import annotations

import dataclasses

import gymnasium
import numpy as np
import pytest

import odin_mj  # noqa: F401  (registers the Gymnasium ids once gymnasium is imported)
from odin_mj import suite
from odin_mj.tasks.follow import Follow
from odin_mj.tasks.registry import (
    FOLLOW,
    FOLLOW_X,
    TASKS,
    TaskSpec,
    load_entry,
    register_task,
    task_spec,
)


class FarFollow(Follow):
    """A toy task: following, rewarded by how near the target is to 4 m instead of 5 m."""

    def get_reward(self, physics) -> float:  # noqa: ANN001
        return -abs(float(self.percept.target.error[0]) + 1.0)


TOY = TaskSpec(
    "toy",
    "far_follow",
    FarFollow,
    config={"target_path": "holdout"},
    time_limit=5.0,
    periods_per_episode=4,
    gymnasium_name="ToyFarFollow",
)


def test_the_builtin_tasks_and_their_ids() -> None:
    assert {("odin", "follow"), ("odin", "follow_x"), ("odin", "avoid")} <= set(TASKS)
    assert FOLLOW.gymnasium_id == "odin_mj/Follow-v0"
    assert FOLLOW_X.gymnasium_id == "odin_mj/FollowX-v0"
    assert task_spec("odin", "avoid").gymnasium_id is None
    assert suite.ALL_TASKS == (("odin", "follow"), ("odin", "follow_x"))  # avoid is unlisted
    for spec in (FOLLOW, FOLLOW_X):  # Gymnasium's registration is the registry's
        entry = gymnasium.registry[spec.gymnasium_id]
        assert entry.kwargs == {"task": spec.name, "domain": spec.domain}
    assert load_entry(FOLLOW.task) is Follow


def test_registering_is_checked() -> None:
    with pytest.raises(TypeError):
        TASKS[("odin", "x")] = FOLLOW  # read-only
    with pytest.raises(ValueError, match="registered already"):
        register_task(dataclasses.replace(FOLLOW, time_limit=10.0))
    with pytest.raises(ValueError, match="Gymnasium id"):
        register_task(dataclasses.replace(FOLLOW, name="follow_again"))
    assert register_task(FOLLOW) is FOLLOW  # the same declaration again: nothing changes
    with pytest.raises(ValueError, match="unknown task odin/swim"):
        task_spec("odin", "swim")
    with pytest.raises(ValueError, match="domain"):
        TaskSpec("a/b", "c", Follow)
    with pytest.raises(TypeError, match="task"):
        TaskSpec("a", "c", "no_colon")
    with pytest.raises(ValueError, match="periods_per_episode"):
        TaskSpec("a", "c", Follow, periods_per_episode=0)
    with pytest.raises(ValueError, match="cannot be loaded"):
        load_entry("odin_mj.tasks.follow:Nothing")


def test_a_toy_task_runs_through_the_suite_and_gymnasium() -> None:
    """Registered from outside through the public registry alone: dm_control's loader and
    gymnasium.make build it, with its settings and its own reward."""
    register_task(TOY)
    env = suite.load("toy", "far_follow", task_kwargs={"random": 3})
    assert isinstance(env.task, FarFollow) and env.task.config.target_path == "holdout"
    ts = env.reset()
    for _ in range(3):
        ts = env.step(np.array([0.2, 0.0, 0.0]))
        expected = -abs(float(ts.observation["target_error"][0]) + 1.0)
        assert ts.reward == pytest.approx(expected)
    env.close()

    genv = gymnasium.make("odin_mj/ToyFarFollow-v0")
    obs, _ = genv.reset(seed=1)
    assert obs.shape == (22,)
    steps = 0
    truncated = False
    while not truncated:
        obs, reward, _, truncated, info = genv.step(np.zeros(3, np.float32))
        steps += 1
    assert steps == TOY.periods_per_episode and "fig11_episode_return" in info
    genv.close()
