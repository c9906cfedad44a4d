"""Where to add what (docs/architecture.md), proved from outside the package: a toy behavior
that learns and a toy task, each added through public registries only, then run in the mission,
``suite.load`` and ``gymnasium.make``. Nothing of odin_mj is edited or monkeypatched.

The toy behavior, "shuttle", learns to swim back and forth along x: each period it should
reverse its surge velocity at ``SHUTTLE_SPEED`` (so it never drifts into a wall). Its state is
ODIN's own surge velocity, its learner the core's ``NeuralQLearner`` (one small network), its
critic how close the velocity reached is to the reversed one. The toy task rewards being 4 m
behind the target instead of the paper's 5 m.
"""

from __future__ import annotations

import shutil

import gymnasium
import numpy as np
import pytest

import odin_mj  # noqa: F401  (registers the Gymnasium ids once Gymnasium is imported)
from odin_mj import suite
from odin_mj.apps.mission import run_mission
from odin_mj.behavior.agent import WEIGHTS_DIR, BehaviorAgent, SoloAgent, load_agent
from odin_mj.behavior.base import BEHAVIORS, Behavior, register_behavior
from odin_mj.behavior.coordination import BehaviorResponse
from odin_mj.learning.checkpoint import read_checkpoint, write_checkpoint
from odin_mj.learning.config import NQLConfig
from odin_mj.learning.learner import NeuralQLearner
from odin_mj.perception.pipeline import PerceptionConfig
from odin_mj.sim.params import MAX_SPEED
from odin_mj.tasks.episode import make_environment, run_periods
from odin_mj.tasks.follow import Follow
from odin_mj.tasks.mission import MissionConfig
from odin_mj.tasks.registry import TASKS, TaskSpec, register_task

SHUTTLE_SPEED = 0.1  #: m/s, the surge speed the toy behavior should reverse to each period


class Shuttle(Behavior):
    """The toy learnt behavior (module docstring)."""

    name = "toy-shuttle"
    weights_file = "toy_shuttle.ckpt"
    training_task = "follow"

    def __init__(self, seed: int = 0) -> None:
        config = NQLConfig(
            hidden=(8,),
            input_range=(MAX_SPEED,),
            input_scaling=True,
            gamma=0.5,
            epsilon=0.3,
            replay_size=2000,
            updates_per_step=4,
            optimizer="adam",
            learning_rate=0.01,
        )
        self.learner = NeuralQLearner(1, config, seed)
        self.rewards_seen: list[float] = []

    def respond(self, percept, explore=False):  # noqa: ANN001, ANN201
        surge = self.learner.act([percept.own_velocity[0]], explore=explore)
        return BehaviorResponse(np.array([surge, 0.0, 0.0]), 0.5)

    def rewards(self, percept):  # noqa: ANN001, ANN201
        # Its critic is of a transition (``reward``), not of one percept: none per DOF here.
        return np.zeros(3)

    @staticmethod
    def reward(prev, new) -> float:  # noqa: ANN001
        """1 at the reversed speed, falling linearly to -1 one shuttle speed away or more."""
        wanted = -SHUTTLE_SPEED if prev.own_velocity[0] >= 0.0 else SHUTTLE_SPEED
        miss = abs(new.own_velocity[0] - wanted) / SHUTTLE_SPEED
        return float(max(1.0 - miss, -1.0))

    def learn(self, prev, applied, new):  # noqa: ANN001
        r = self.reward(prev, new)
        self.rewards_seen.append(r)
        self.learner.update([prev.own_velocity[0]], float(applied[0]), r, [new.own_velocity[0]])

    def solo_command(self, response):  # noqa: ANN001, ANN201
        return response.velocity  # alone, the behavior is fully in charge

    def save(self, path, metadata=None):  # noqa: ANN001
        write_checkpoint(path, {"learner": self.learner.checkpoint(), "meta": metadata or {}})

    @classmethod
    def load(cls, path):  # noqa: ANN001, ANN206
        data = read_checkpoint(path)
        behavior = cls()
        behavior.learner = NeuralQLearner.from_checkpoint(data["learner"])
        return behavior, data["meta"]


class NearFollow(Follow):
    """The toy task: following, rewarded by how near the target is to 4 m ahead."""

    def get_reward(self, physics) -> float:  # noqa: ANN001
        return -abs(float(self.percept.target.error[0]) + 1.0)


NEAR = TaskSpec(
    "toy",
    "near_follow",
    NearFollow,
    time_limit=6.0,
    periods_per_episode=5,
    gymnasium_name="ToyNearFollow",
)


@pytest.fixture(scope="module")
def extended():
    """The toy behavior and task registered (the behavior removed again afterwards; the task
    registry holds its declaration for the rest of the session, as a user's would)."""
    register_behavior(Shuttle)
    if NEAR.key not in TASKS:
        register_task(NEAR)
    yield
    BEHAVIORS.pop(Shuttle.name)


def _greedy_reward(env, behavior: Shuttle, periods: int) -> float:  # noqa: ANN001
    """Mean critic of the greedy policy over ``periods`` (no learning)."""
    rewards: list[float] = []
    run_periods(
        env,
        SoloAgent(behavior),
        periods,
        on_period=lambda p: rewards.append(Shuttle.reward(p.prev, p.new)),
    )
    return float(np.mean(rewards))


@pytest.fixture(scope="module")
def trained(extended, tmp_path_factory):
    """The toy behavior trained for a short run in the follow task (ground-truth perception:
    the toy sees only its own velocity), and a weights folder holding it beside the shipped
    weights."""
    env = make_environment(MissionConfig(perception=PerceptionConfig(ground_truth=True)))
    behavior = Shuttle(seed=3)
    before = _greedy_reward(env, behavior, 10)
    run_periods(env, SoloAgent(behavior), 150, explore=True, learn=True)
    after = _greedy_reward(env, behavior, 10)
    env.close()
    folder = tmp_path_factory.mktemp("weights")
    for f in WEIGHTS_DIR.glob("*.ckpt"):
        shutil.copy(f, folder / f.name)
    behavior.save(folder / Shuttle.weights_file, {"trained_periods": 150})
    return {"behavior": behavior, "before": before, "after": after, "weights": folder}


def test_the_toy_behavior_learns(trained):
    """Its greedy policy's reward rises over a short training run (150 periods), and so does
    the critic of the run itself. Measured on seeds 0-7: greedy -0.99..-0.81 before, -0.29..0.04
    after (rise 0.52 to 1.03); the margin asserted is 0.3."""
    assert trained["after"] > trained["before"] + 0.3, trained
    seen = trained["behavior"].rewards_seen
    assert np.mean(seen[-30:]) > np.mean(seen[:30]) + 0.3


def test_the_toy_behavior_runs_in_the_mission(trained, tmp_path):
    """Below the shipped two, through the coordinator spec's ``+BEHAVIOR`` and a weights
    folder: the mission loads it by its registered name and writes its metrics."""
    metrics = run_mission(
        seconds=5,
        coordinator="hybrid:+toy-shuttle",
        weights=trained["weights"],
        out=tmp_path / "mission",
        video=False,
        progress=False,
    )
    assert metrics["coordinator"] == "hybrid:+toy-shuttle"
    agent = load_agent(trained["weights"], "hybrid:+toy-shuttle")
    assert [b.name for b in agent.behaviors][-1] == "toy-shuttle"
    assert (tmp_path / "mission" / "metrics.json").is_file()


def test_the_toy_behavior_drives_a_suite_environment(trained):
    """dm_control's ``suite.load`` environment stepped by the coordinated agent with the toy
    behavior in it (through the suite's ``percept_from_observation``)."""
    shipped = load_agent()
    agent = BehaviorAgent([*shipped.behaviors, trained["behavior"]], "hybrid")
    env = suite.load("odin", "follow", task_kwargs={"random": 1})
    time_step = env.reset()
    for _ in range(3):
        decision = agent.act(suite.percept_from_observation(time_step.observation))
        assert "toy-shuttle" in decision.responses
        time_step = env.step(agent.command(decision))
    env.close()


def test_the_toy_task_is_built_by_every_front_door(extended):
    env = suite.load("toy", "near_follow", task_kwargs={"random": 2})
    time_step = env.reset()
    time_step = env.step(np.zeros(3))
    assert time_step.reward == pytest.approx(-abs(env.task.percept.target.error[0] + 1.0))
    env.close()
    genv = gymnasium.make(NEAR.gymnasium_id)
    obs, _ = genv.reset(seed=2)
    assert genv.observation_space.contains(obs)
    _, reward, terminated, truncated, _ = genv.step(genv.action_space.sample())
    assert np.isfinite(reward) and reward <= 0.0
    genv.close()
