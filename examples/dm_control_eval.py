"""Evaluate the shipped agent in the dm_control environment of the mission.

``suite.load("odin", "follow")`` is the paper's target-following mission as a dm_control
environment (one step is one 1 s behavior period); ``suite.BehaviorController`` is the shipped
learnt behaviors and a coordinator as a policy on its time steps. The script runs one episode
and prints the return and how much of it the target was in view.

    python examples/dm_control_eval.py [--coordinator schema] [--seconds 600] [--short]
"""

import argparse

import numpy as np

from odin_mj import suite


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--coordinator", default="hybrid", help="hybrid, hybrid-paper, ...")
    parser.add_argument("--seconds", type=float, default=600.0, help="episode length (s)")
    parser.add_argument("--short", action="store_true", help="a 5 s episode (a smoke test)")
    args = parser.parse_args()
    seconds = 5.0 if args.short else args.seconds

    env = suite.load("odin", "follow", task_kwargs={"random": 0, "time_limit": seconds})
    policy = suite.BehaviorController(args.coordinator)
    time_step = env.reset()
    rewards, visible = [], []
    while not time_step.last():
        time_step = env.step(policy(time_step))
        rewards.append(time_step.reward)
        visible.append(time_step.observation["target_visible"][0] > 0.5)
    print(
        f"{args.coordinator}: {len(rewards)} periods, return {np.sum(rewards):.1f}, "
        f"target in view {np.mean(visible):.0%}"
    )


if __name__ == "__main__":
    main()
