"""The ceiling of Fig. 11's score: a hand-written policy on the same task and exploration.

A proportional law with velocity feed-forward, a = clip(kp x_t + kv v_xt / v_max), rounded to
the learner's 21 action levels, played epsilon-greedily (epsilon = 0.2, uniform over the 21
levels) on the target-following x task of ``odin-mj train`` (camera in the loop, 1000
iterations an episode, the episode start drawn as training draws it). No learning.

    .venv/bin/python training/reference_policy.py            # default gains, 2 episodes each
    .venv/bin/python training/reference_policy.py 2,1 1,0    # kp,kv pairs
"""

from __future__ import annotations

import sys

import numpy as np

import odin_mj  # noqa: F401  (sets MUJOCO_GL before MuJoCo loads)
from odin_mj.apps.train import make_training_environment, run_episode
from odin_mj.apps.trial import TrainConfig, episode_rng
from odin_mj.behavior.base import Behavior
from odin_mj.behavior.behaviors import target_rewards
from odin_mj.behavior.coordination import BehaviorResponse
from odin_mj.sim.control import MAX_SPEED_MPS

EPSILON = 0.2


class ProportionalPolicy(Behavior):
    """A hand-written target-following behavior (the ``Behavior`` interface), learning
    nothing."""

    name = "proportional-reference"

    def __init__(self, kp: float, kv: float, seed: int) -> None:
        self.kp, self.kv = kp, kv
        self.rng = np.random.default_rng(seed)
        self.levels = np.linspace(-1.0, 1.0, 21)

    def respond(self, percept, explore: bool = False) -> BehaviorResponse:  # noqa: ANN001
        t = percept.target
        a = np.clip(
            self.kp * np.asarray(t.error) + self.kv * np.asarray(t.velocity) / MAX_SPEED_MPS, -1, 1
        )
        a = self.levels[np.abs(self.levels[None, :] - a[:, None]).argmin(axis=1)]
        if explore:
            random = self.rng.random(3) < EPSILON
            a[random] = self.rng.choice(self.levels, int(random.sum()))
        a[1:] = 0.0  # the x DOF only, as the learner
        return BehaviorResponse(a, t.activation)

    def rewards(self, percept) -> np.ndarray:  # noqa: ANN001
        return target_rewards(percept)

    def learn(self, prev, applied, new) -> None:  # noqa: ANN001
        pass


def main(specs: list[str]) -> None:
    cfg = TrainConfig()
    env = make_training_environment(cfg, 0)
    for spec in specs or ["2,1", "1,1", "1,0"]:
        kp, kv = map(float, spec.split(","))
        scores = [
            run_episode(cfg, env, ProportionalPolicy(kp, kv, s), episode_rng(123, s))
            for s in range(2)
        ]
        print(f"kp {kp:g}, kv {kv:g}: episode rewards {scores}", flush=True)
    env.task.close()


if __name__ == "__main__":
    main(sys.argv[1:])
