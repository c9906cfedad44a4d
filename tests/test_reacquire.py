"""The designed re-acquisition behavior: active only while the target is lost."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from odin_mj.behavior.agent import load_agent
from odin_mj.behavior.base import behavior_class
from odin_mj.behavior.reacquire import ReacquireConfig, TargetReacquireBehavior, spiral_offset
from odin_mj.perception.pipeline import PerceptionConfig
from odin_mj.sim.params import MAX_SPEED
from odin_mj.tasks.episode import make_environment, run_periods
from odin_mj.tasks.mission import MissionConfig

DESIRED = np.array([5.0, 0.0, 0.0])


def percept(visible: bool, error=(0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0), own=(0, 0, 0)):  # noqa: ANN001, ANN201
    target = SimpleNamespace(
        error=np.array(error if visible else (0.0, 0.0, 0.0), dtype=float),
        velocity=np.array(velocity if visible else (0.0, 0.0, 0.0), dtype=float),
        visible=visible,
        activation=1.0 if visible else 0.0,
    )
    return SimpleNamespace(target=target, detection=None, own_velocity=np.array(own, float))


def test_registered_and_not_learnt():
    assert behavior_class("reacquire-target") is TargetReacquireBehavior
    assert TargetReacquireBehavior.learnt is False


def test_idle_while_seen_then_steers_toward_the_last_seen_place():
    b = TargetReacquireBehavior()
    # Seen 1.5 m to the left and 1 m too far, moving left at 0.1 m/s.
    for _ in range(3):
        r = b.respond(percept(True, (1.0, 1.5, 0.0), (0.0, 0.1, 0.0)))
        assert r.activation == 0.0 and not r.velocity.any()
    lost = b.respond(percept(False))
    assert lost.activation == 1.0  # unseen for one period: it takes over
    # Toward where the target went (forward and left), its velocity fed forward, capped at
    # max_command of ODIN's top speed.
    cap = ReacquireConfig().max_command

    def command(offset):  # noqa: ANN001, ANN202
        v = (0.15 * np.asarray(offset) + np.array([0.0, 0.1, 0.0])) / MAX_SPEED
        return v * min(1.0, cap / np.linalg.norm(v))

    np.testing.assert_allclose(lost.velocity, command([1.0, 1.6, 0.0]), rtol=1e-9)
    # ODIN moving toward it shrinks the remaining offset (dead reckoning of its own velocity).
    moving = b.respond(percept(False, own=(0.2, 0.3, 0.0)))
    assert moving.activation == 1.0
    np.testing.assert_allclose(b.displacement, [0.2, 0.3, 0.0])
    np.testing.assert_allclose(b.predicted_target() - DESIRED, [1.0, 1.7, 0.0])
    np.testing.assert_allclose(moving.velocity, command([0.8, 1.4, 0.0]), rtol=1e-9)
    # Seen again: idle, and the memory restarts from the new sighting.
    again = b.respond(percept(True, (0.0, 0.2, 0.0)))
    assert again.activation == 0.0 and b.unseen_periods == 0
    np.testing.assert_allclose(b.last_seen_position, [5.0, 0.2, 0.0])


def test_same_percept_twice_does_not_advance_the_memory():
    b = TargetReacquireBehavior()
    b.respond(percept(True, (0.0, 1.0, 0.0), (0.0, 0.1, 0.0)))
    p = percept(False, own=(0.0, 0.1, 0.0))
    first = b.respond(p)
    assert b.respond(p) is first
    assert b.unseen_periods == 1


def test_min_unseen_periods_delays_the_takeover():
    b = TargetReacquireBehavior(ReacquireConfig(min_unseen_periods=3))
    b.respond(percept(True))
    assert [b.respond(percept(False)).activation for _ in range(4)] == [0.0, 0.0, 1.0, 1.0]


def test_search_sweeps_and_backs_off_after_the_prediction():
    cfg = ReacquireConfig(predict_s=5.0)
    b = TargetReacquireBehavior(cfg)
    b.respond(percept(True, (0.0, 0.5, 0.0), (0.0, 0.1, 0.0)))
    goals = []
    for _ in range(60):
        r = b.respond(percept(False))
        assert r.activation == 1.0 and np.linalg.norm(r.velocity) <= cfg.max_command + 1e-12
        goals.append(b.goal())
    goals = np.array(goals)
    # During the prediction the goal follows the extrapolated target; then it sweeps.
    np.testing.assert_allclose(goals[4], [0.0, 1.0, 0.0], atol=1e-9)
    search = goals[6:]
    assert np.ptp(search[:, 1]) > 2.0 and np.ptp(search[:, 2]) > 1.0  # sideways and vertically
    assert search[-1, 0] < -2.0  # backed off along x, up to backoff_m
    assert np.all(search[:, 0] >= -cfg.backoff_m - 1e-9)
    # The first sweep goes the way the target was heading (+y).
    assert search[1, 1] > goals[5, 1]


def test_spiral_expands_within_its_extent():
    pts = np.array([spiral_offset(d, 1.0, (3.0, 2.0)) for d in np.linspace(0, 40, 400)])
    assert np.abs(pts[:, 0]).max() == pytest.approx(3.0)
    assert np.abs(pts[:, 1]).max() == pytest.approx(2.0)
    radius = np.abs(pts).max(axis=1)
    assert radius[:50].max() < radius[150:250].max()  # it grows
    np.testing.assert_allclose(spiral_offset(0.5, 1.0, (3, 2), first=(-1, 1)), [-0.5, 0.0])


def test_load_agent_builds_it_without_weights(tmp_path):
    agent = load_agent()  # the mission's default: the designed behavior below the learnt ones
    assert [b.name for b in agent.behaviors] == [
        "obstacle-avoidance",
        "target-following",
        "reacquire-target",
    ]
    without = load_agent(coordinator="hybrid:-reacquire-target")
    assert [b.name for b in without.behaviors] == ["obstacle-avoidance", "target-following"]
    assert without.coordinator_name == "hybrid:-reacquire-target"
    alone = load_agent(tmp_path, behaviors=("reacquire-target",))  # no weight files needed
    assert isinstance(alone.behaviors[0], TargetReacquireBehavior)
    with pytest.raises(ValueError, match="unknown behavior"):
        load_agent(coordinator="hybrid:+no-such-behavior")
    with pytest.raises(ValueError, match="behaviors are"):
        load_agent(coordinator="hybrid:+reacquire-target")  # there already
    velocity = load_agent(
        coordinator="hybrid-paper:command=velocity:-target-following:-reacquire-target"
    )
    assert velocity.command_rule == "velocity"
    assert [b.name for b in velocity.behaviors] == ["obstacle-avoidance"]


def _blackout_run(spec: str, lost: tuple[float, float]):  # noqa: ANN202
    agent = load_agent(coordinator=spec)
    config = MissionConfig(perception=PerceptionConfig(ground_truth=True), target_lost=lost)
    env = make_environment(config, "follow", path_time0=0.0)
    periods = []
    run_periods(env, agent, int(lost[0] + lost[1]) + 2, on_period=periods.append)
    errors = [env.physics.target_position_body()]
    env.task.close()
    return periods, errors[-1]


def test_after_a_blackout_it_steers_toward_the_target():
    # The default path: from t = 8 s the target heads off to ODIN's left (body +y). The camera
    # loses it from t = 14 s for 16 s.
    lost = (14.0, 16.0)
    periods, _ = _blackout_run("hybrid", lost)
    seen = np.array([p.prev.target.visible for p in periods])
    active = np.array([p.decision.responses["reacquire-target"].activation for p in periods])
    np.testing.assert_array_equal(active, (~seen).astype(float))  # active exactly while unseen
    assert (~seen).sum() >= 14
    # Toward where the target was last seen (left) during the blackout, while target following,
    # blind, proposes nothing.
    blind = [p for p in periods if not p.prev.target.visible]
    assert np.mean([p.command[1] for p in blind]) > 0.1
    assert all(p.decision.responses["target-following"].activation == 0.0 for p in blind)
    # And it finds it: the target is seen again when the blackout ends, nearer the middle of
    # the view than without the behavior.
    after = periods[-1].new
    assert after.target.visible
    without, _ = _blackout_run("hybrid:-reacquire-target", lost)
    assert abs(after.target.error[1]) < abs(without[-1].new.target.error[1])
