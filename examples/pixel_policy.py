"""A policy on pixels: Stable-Baselines3's PPO with a CNN on the onboard camera's image.

``odin_mj/FollowPixels-v0`` observes the 160 x 120 RGB frame the target detector reads each 1 s
behavior period (no second render), the action is the normalised body velocity. With
``--sonar`` the observation is a ``Dict`` of the image and the eight sonar ranges
(``odin_mj/FollowPixelsSonar-v0``) and the policy SB3's ``MultiInputPolicy``. A few hundred steps
show the loop working; a policy that follows the target from pixels needs far more.

    python examples/pixel_policy.py [--steps 256] [--sonar] [--short]
"""

import argparse

import gymnasium as gym
from stable_baselines3 import PPO

import odin_mj  # noqa: F401  (registers the environments)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=256, help="environment steps to learn from")
    parser.add_argument("--sonar", action="store_true", help="the image and the sonar ranges")
    parser.add_argument("--short", action="store_true", help="32 steps (a smoke test)")
    args = parser.parse_args()
    steps = 32 if args.short else args.steps

    env_id = "odin_mj/FollowPixelsSonar-v0" if args.sonar else "odin_mj/FollowPixels-v0"
    policy = "MultiInputPolicy" if args.sonar else "CnnPolicy"
    env = gym.make(env_id)
    model = PPO(policy, env, n_steps=32, batch_size=16, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=steps)

    observation, _ = env.reset(seed=1)
    total = 0.0
    for _ in range(5):
        action, _ = model.predict(observation, deterministic=True)
        observation, reward, terminated, truncated, _ = env.step(action)
        total += float(reward)
        if terminated or truncated:
            break
    env.close()
    print(f"PPO ({policy}) on {env_id} after {steps} steps: reward {total:.2f} over 5 periods")


if __name__ == "__main__":
    main()
