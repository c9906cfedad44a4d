"""Off-the-shelf reference in the simulator: Stable-Baselines3 DQN on the Fig. 11 task.

The task and protocol of ``odin-mj train target-following --dof x`` (odin_mj/apps/train.py), as
the registered Gymnasium environment ``odin_mj/FollowX-v0`` (odin_mj/tasks/gymnasium_env.py,
over the dm_control task ``odin_mj.tasks.follow.FollowX``, the registry's ("odin", "follow_x")):
the x-DOF training path, the camera detector and alpha-beta filter in the loop, Table II's
critic on x, 1 s periods, episodes of 1000 periods that start at a random time along the path, a
lost target put back after 10 unseen periods, the command stopped while the target is unseen
(the behavior's activation, ``stop_when_unseen``), epsilon = 0.2 throughout and the
training-time accumulated reward of each episode recorded (``info["fig11_episode_return"]``).
Each episode's start is drawn from odin-mj train's per-episode generator of the trial's seed, so
trials see the starts of the Fig. 11 run's first trials. The learner is SB3's DQN as in
training/sb3_reference.py (the stand-in reference): an MLP 64-64 (ReLU) with one output per
action, Adam 0.001, buffer 10000, batch 32, target copied every 100 steps, one update a step. No
loop here: ``DQN.learn`` steps the environment; a wrapper only records the returns and seeds the
starts.

    .venv/bin/pip install -e ".[reference]"
    OMP_NUM_THREADS=1 .venv/bin/python training/sb3_simulator.py --trials 4 --workers 2
    OMP_NUM_THREADS=1 .venv/bin/python training/sb3_simulator.py --own-velocity \
        --out runs/sb3_simulator_own

Writes OUT/results.json and results.md. ``--own-velocity`` gives the DQN the state of the
default learner, ``sonql-own``: (x_t, v_xt, u_x) with ODIN's own velocity, and the saturated-
error reset; without it, Table II's (x_t, v_xt) and only the lost-target reset. Either way the
observation also carries the environment's visibility flag (``target_visible``).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

import odin_mj  # noqa: F401  (sets MUJOCO_GL before MuJoCo loads; registers the Gymnasium ids)

sys.path.insert(0, str(Path(__file__).resolve().parent))  # sb3_reference, in workers too

OUT = Path("runs/sb3_simulator")
THRESHOLD = 900.0
EPISODES = 10
N_ACTIONS = 21
PERIODS = 1000  #: Fig. 11's iterations per episode


def fig11_env(trial_seed: int, own_velocity: bool):  # noqa: ANN201 (a gymnasium.Wrapper)
    """The discrete FollowX environment of one trial, recording Fig. 11's episode returns."""
    import gymnasium as gym

    from odin_mj.apps.trial import episode_rng

    class Fig11Episodes(gym.Wrapper):
        """``episode_returns``: each finished Fig. 11 episode's accumulated reward. Before a
        fresh start, the task draws its start from odin-mj train's generator for that
        episode (``seed_episode``); re-placements inside an episode draw nothing."""

        def __init__(self, env: gym.Env) -> None:
            super().__init__(env)
            self.episode_returns: list[float] = []

        def reset(self, **kwargs: Any):  # noqa: ANN201
            base = self.env.unwrapped
            if base.next_reset_is_fresh or kwargs.get("seed") is not None:
                base.task.seed_episode(episode_rng(trial_seed, len(self.episode_returns)))
            return self.env.reset(**kwargs)

        def step(self, action: Any):  # noqa: ANN201
            result = self.env.step(action)
            if "fig11_episode_return" in result[4]:
                self.episode_returns.append(float(result[4]["fig11_episode_return"]))
            return result

    env = gym.make(
        "odin_mj/FollowX-v0",
        discrete_actions=N_ACTIONS,
        periods_per_episode=PERIODS,
        own_velocity=own_velocity,
        saturated_reset=own_velocity,
        stop_when_unseen=True,
    )
    return Fig11Episodes(env)


def _trial(args: tuple[int, int, bool]) -> tuple[int, int, list[float], float]:
    import torch
    from sb3_reference import DQN_KWARGS  # the stand-in reference's settings
    from stable_baselines3 import DQN

    from odin_mj.apps.trial import TrainConfig, seed_of_trial

    torch.set_num_threads(1)
    k, episodes, own = args
    trial_seed = seed_of_trial(TrainConfig(), k)  # the Fig. 11 run's trial seeds
    env = fig11_env(trial_seed, own)
    start = time.perf_counter()
    model = DQN("MlpPolicy", env, seed=k, device="cpu", verbose=0, **DQN_KWARGS)
    model.learn(total_timesteps=episodes * PERIODS)
    env.close()
    returns = env.episode_returns
    if len(returns) != episodes:
        raise RuntimeError(f"expected {episodes} episodes, got {len(returns)}")
    return k, trial_seed, returns, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trials", type=int, default=4)
    parser.add_argument("--episodes", type=int, default=EPISODES)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument(
        "--own-velocity",
        action="store_true",
        help="observe ODIN's own velocity too, with the saturated-error reset (sonql-own's state)",
    )
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    trials: dict[int, dict] = {}
    start = time.perf_counter()
    with mp.get_context("spawn").Pool(args.workers) as pool:
        jobs = [(k, args.episodes, args.own_velocity) for k in range(args.trials)]
        for k, seed, rewards, wall in pool.imap_unordered(_trial, jobs):
            trials[k] = {"trial": k, "seed": seed, "episode_rewards": rewards, "wall_s": wall}
            print(f"trial {k}: {wall:.0f} s, rewards {[round(r) for r in rewards]}", flush=True)
    r = np.array([trials[k]["episode_rewards"] for k in sorted(trials)])
    counts = (r >= THRESHOLD).sum(axis=0).tolist()
    summary = {
        "task": "odin-mj train target-following --dof x protocol, camera in the loop, "
        "gymnasium odin_mj/FollowX-v0 (21 actions, stop when unseen)"
        + (", own-velocity input and saturated reset" if args.own_velocity else ""),
        "learner": "stable-baselines3 DQN, see training/sb3_reference.py DQN_KWARGS",
        "trials": [trials[k] for k in sorted(trials)],
        "trials_ge_900": counts,
        "mean": r.mean(axis=0).round(1).tolist(),
        "wall_time_s": round(time.perf_counter() - start, 1),
    }
    (args.out / "results.json").write_text(json.dumps(summary, indent=1))
    from simulator_ablation import table_line

    name = "sb3-dqn+own" if args.own_velocity else "sb3-dqn"
    line = table_line(
        f"{name} (simulator, {len(r)} trials)", r, "SB3 DQN 64-64 ReLU, one output per action"
    )
    (args.out / "results.md").write_text(line + "\n")
    print(line)


if __name__ == "__main__":
    main()
