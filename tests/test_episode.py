"""The one loop (odin_mj.tasks.episode): periods, learning hooks and honest transitions.

A re-placement of the vehicle (a lost target, a saturated error, the exploration schedule) is a
jump the vehicle did not make: it must never be learnt from or scored. The loop learns from
(prev, command, new) of each period, where ``new`` is the percept the vehicle reached at the
end of that period, before any re-placement; the next period starts from the new place.
"""

import numpy as np
import pytest

from odin_mj.behavior.base import Behavior
from odin_mj.behavior.behaviors import target_following_rewards
from odin_mj.behavior.coordination import BehaviorResponse
from odin_mj.perception.pipeline import PerceptionConfig
from odin_mj.tasks.episode import make_environment, run_periods
from odin_mj.tasks.mission import MissionConfig
from odin_mj.tasks.paths import TargetPath
from odin_mj.tasks.registry import load_entry, task_spec


class Recorder(Behavior):
    """Backs away from the target (so the error saturates at 3 m) and records what it learns."""

    name = "recorder"

    def __init__(self) -> None:
        self.learnt = []

    def respond(self, percept, explore=False):
        return BehaviorResponse(np.array([-1.0, 0.0, 0.0]), 1.0)

    def rewards(self, percept):
        if not percept.target.visible:
            return np.full(3, -1.0)
        return target_following_rewards(percept.target.error)

    def learn(self, prev, applied, new):
        self.learnt.append((prev, new))


class _Solo:
    def __init__(self, behavior):
        self.behavior = behavior

    def act(self, percept, explore=False):
        return self.behavior.respond(percept, explore)

    def command(self, response):
        return response.velocity * response.activation

    def learn(self, prev, applied, new):
        self.behavior.learn(prev, applied, new)


def _env(**overrides):
    # The target parked mid-pool: backing away saturates the error and triggers the reset rule.
    path = TargetPath.from_waypoints(np.array([[0, 0, 4.0, -4.0], [100, 0, 4.0, -4.0]]))
    settings = {"lost_reset_periods": 3, "saturated_counts_as_lost": True, **overrides}
    cfg = MissionConfig(
        perception=PerceptionConfig(ground_truth=True), reward_dofs=(0,), **settings
    )
    return make_environment(cfg, "follow", path=path, path_time0=0.0)


def test_a_replacement_is_never_learnt_across_or_scored():
    env, behavior = _env(), Recorder()
    periods = []
    total = run_periods(env, _Solo(behavior), 40, learn=True, on_period=periods.append)
    env.task.close()
    ends = [p.index for p in periods if p.time_step.last()]
    assert len(ends) >= 3, "the saturated error should have re-placed the vehicle"
    assert len(behavior.learnt) == 40  # one transition a period, none for the jumps
    for p, (prev, new) in zip(periods, behavior.learnt, strict=True):
        assert prev is p.prev and new is p.new
        # Backing away at full speed for one period never takes the error from 3 m to ~0.
        assert not (prev.target.error[0] >= 2.9 and abs(new.target.error[0]) < 1.0)
    for k in ends:
        before, after = periods[k], periods[k + 1] if k + 1 < len(periods) else None
        assert before.new.target.error[0] >= 3.0  # the period's real outcome, saturated
        if after is not None:
            assert after.prev is not before.new  # the next period starts at the new place
            assert abs(after.prev.target.error[0]) < 0.5
    # The return is the critic of the percepts the vehicle reached, never a post-jump one.
    expected = sum(float(target_following_rewards(p.new.target.error)[0]) for p in periods)
    assert total == expected


def test_exploration_replacements_are_truncations_too():
    env, behavior = _env(lost_reset_periods=0, replace_every=5, replace_dofs=(0,)), Recorder()
    periods = []
    run_periods(env, _Solo(behavior), 12, learn=True, on_period=periods.append)
    env.task.close()
    assert [p.index for p in periods if p.time_step.last()] == [4, 9]
    assert all(p.time_step.discount == 1.0 for p in periods)  # truncations, not terminals
    assert env.task.replacements == 2


def test_same_seed_same_periods():
    def run():
        env = make_environment(MissionConfig(), "follow", seed=3, random=3)
        periods = []
        run_periods(env, _Solo(Recorder()), 3, on_period=periods.append)
        env.task.close()
        return [(p.new.target.error.copy(), p.time_step.reward) for p in periods]

    for (e1, r1), (e2, r2) in zip(run(), run(), strict=True):
        np.testing.assert_array_equal(e1, e2)
        assert r1 == r2


def test_make_environment_builds_the_registered_tasks():
    """Training's environments come from the registry: "follow" is the suite's ``follow``
    over the given settings, "avoid" obstacle avoidance's task; an unknown name is refused."""
    for name in ("follow", "avoid"):
        env = make_environment(MissionConfig(), name, seed=2, random=2)
        assert type(env.task) is load_entry(task_spec("odin", name).task)
        assert env.task.seed == 2 and env.physics.vehicle.physics is env.physics
        env.close()
    with pytest.raises(ValueError, match="unknown task odin/swim"):
        make_environment(MissionConfig(), "swim")
