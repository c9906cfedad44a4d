"""Train Stable-Baselines3's PPO on Fig. 11's task through Gymnasium.

``import odin_mj`` registers ``odin_mj/FollowX-v0``: target following along x, one step per
1 s behavior period, with a continuous velocity command (``discrete_actions=21`` gives the
paper's 21-action set instead). A few hundred steps show the loop working; learning the task
takes tens of thousands (the paper's learner does it in 10 000: ``odin-mj train``).

    python examples/gymnasium_ppo.py [--steps 512] [--short]
"""

import argparse

import gymnasium as gym
from stable_baselines3 import PPO

import odin_mj  # noqa: F401  (registers the environments)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=512, help="environment steps to learn from")
    parser.add_argument("--short", action="store_true", help="64 steps (a smoke test)")
    args = parser.parse_args()
    steps = 64 if args.short else args.steps

    env = gym.make("odin_mj/FollowX-v0")
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=2, seed=0, verbose=0)
    model.learn(total_timesteps=steps)

    observation, _ = env.reset(seed=1)
    total = 0.0
    for _ in range(20):
        action, _ = model.predict(observation, deterministic=True)
        observation, reward, terminated, truncated, _ = env.step(action)
        total += float(reward)
        if terminated or truncated:
            break
    env.close()
    print(f"PPO after {steps} steps: reward {total:.1f} over 20 greedy periods")


if __name__ == "__main__":
    main()
