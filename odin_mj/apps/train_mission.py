"""``odin-mj train mission``: every behavior and DOF learnt at once, in the mission (the paper's
future work, section VI: "all the behaviors will be learnt at the same time").

A trial trains both behaviors from scratch, all three DOFs each, on the mission's target path
with the coordinator in the loop: every period both behaviors explore (epsilon-greedy), the
coordinator merges their responses, the merged command is applied, and every behavior learns
off-policy from that applied command (section III), whoever had control. The camera and the
sonars are in the loop as in the mission. Choices where the paper is silent:

- The task is the mission's (``FollowTask`` on ``TrainConfig.mission_path``, default the
  ``default`` path; a comma-separated list cycles its paths episode by episode, ``train-x`` /
  ``-y`` / ``-z`` naming a DOF's own training path and ``random`` a new generated path for
  every episode: odin_mj.apps.mission_paths) with target following's training rules: a
  target lost (or, with ``saturated_reset``, seen only at the 3 m end of Table II's range)
  for 10 periods re-places ODIN behind it, a fresh start holds still for one period; each
  episode starts at a random time along the path. Re-placements end the transition, as in
  every training.
- The learner preset and its overrides apply to both behaviors (Table I's and Table II's
  network presets respectively); target following takes ODIN's own velocity as in
  ``odin-mj train``.
- An episode's reward (``episode_rewards``, Fig. 11's units) is the environment's: the mean
  over x, y, z of Table II's critic. ``episode_rewards_by_behavior`` adds each behavior's own
  critic per DOF, summed over the episode (obstacle avoidance: Table I's).

A trial's two weights files and its spec file (``spec.json``, odin_mj.apps.trial) are written
after every episode into ``trials/trial_KK/`` as one folder swap (a new folder renamed into
place), so an interrupted run resumes from its last finished episode with both behaviors from
that same episode, and a folder of another configuration is refused; the folder is a weights
folder: ``odin-mj mission --weights DIR/trials/trial_00``.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np

from odin_mj.apps.mission_paths import RANDOM_ITEM, episode_path, path_cycle
from odin_mj.apps.trial import (
    SPEC_FILE,
    TrainConfig,
    episode_rng,
    make_training_config,
    nql_config_for,
    read_spec,
    seed_of_trial,
    spec_conflict,
    write_spec,
)
from odin_mj.behavior.agent import MISSION_BEHAVIORS, BehaviorAgent, learnt_behaviors
from odin_mj.behavior.base import behavior_class
from odin_mj.tasks.episode import Period, make_environment, run_periods

DOF_NAMES = ("x", "y", "z")


def _behavior_seed(trial_seed: int, index: int) -> int:
    return int(np.random.SeedSequence([trial_seed, 11, index]).generate_state(1)[0])


def _new_behaviors(cfg: TrainConfig, trial_seed: int) -> list:
    return [
        behavior_class(name)(nql_config_for(cfg, name), _behavior_seed(trial_seed, i), (0, 1, 2))
        for i, name in enumerate(learnt_behaviors())
    ]


def _load_behaviors(cfg: TrainConfig, folder: Path) -> tuple[list, dict]:
    """The behaviors of a trial folder, refused (ValueError naming the fields) where its
    spec.json says another configuration wrote them."""
    record = read_spec(folder / SPEC_FILE)
    conflict = None if record is None else spec_conflict(record, cfg)
    if conflict:
        raise ValueError(f"{folder} holds a trial of another configuration: {conflict}")
    loaded, meta = [], {}
    for name in learnt_behaviors():
        cls = behavior_class(name)
        behavior, m = cls.load(folder / cls.weights_file, expected_config=nql_config_for(cfg, name))
        loaded.append(behavior)
        meta = meta or m
    return loaded, meta


def _save_behaviors(behaviors: list, folder: Path, metadata: dict, cfg: TrainConfig) -> None:
    """Both files and the spec file into a new folder, then one rename swaps it in (see the
    module docstring)."""
    new, old = folder.with_name(folder.name + ".new"), folder.with_name(folder.name + ".old")
    shutil.rmtree(new, ignore_errors=True)
    new.mkdir(parents=True)
    write_spec(new / SPEC_FILE, cfg)
    for b in behaviors:
        if b.learnt:
            b.save(new / b.weights_file, metadata)
    if folder.exists():
        os.replace(folder, old)
    os.replace(new, folder)
    shutil.rmtree(old, ignore_errors=True)


def _recover(folder: Path) -> None:
    """A run killed between the two renames of ``_save_behaviors`` left only ``.old``."""
    old = folder.with_name(folder.name + ".old")
    if not folder.exists() and old.exists():
        os.replace(old, folder)


def make_mission_training_environment(cfg: TrainConfig, seed: int, path):  # noqa: ANN001
    """The mission's task with target following's training rules (module docstring), on
    `path` (a TargetPath: ``episode_path``'s for the episode)."""
    return make_environment(make_training_config(cfg), "follow", seed=seed, path=path)


def run_mission_episode(
    cfg: TrainConfig, env, agent: BehaviorAgent, rng: np.random.Generator
) -> dict:
    """One episode of ``cfg.iterations`` periods, every behavior exploring and learning; returns
    the environment's return and each behavior's critic summed per DOF."""
    env.task.seed_episode(rng)
    learners = [b for b in agent.behaviors if b.learnt]
    sums = {b.name: np.zeros(3) for b in learners}

    def on_period(p: Period) -> None:
        for b in learners:
            sums[b.name] += b.rewards(p.new)

    total = run_periods(env, agent, cfg.iterations, explore=True, learn=True, on_period=on_period)
    return {
        "reward": total,
        "by_behavior": {
            name: dict(zip(DOF_NAMES, map(float, s), strict=True)) for name, s in sums.items()
        },
    }


def run_mission_trial(cfg: TrainConfig, trial: int, out: Path, progress=None) -> dict:  # noqa: ANN001
    """Train trial ``trial`` of ``odin-mj train mission``, resuming from its folder."""
    seed = seed_of_trial(cfg, trial)
    folder = out / "trials" / f"trial_{trial:02d}"
    folder.parent.mkdir(parents=True, exist_ok=True)
    _recover(folder)
    rewards: list[float] = []
    by_behavior: list[dict] = []
    if folder.exists():
        behaviors, meta = _load_behaviors(cfg, folder)
        rewards = list(meta["episode_rewards"])
        by_behavior = list(meta["episode_rewards_by_behavior"])
        if progress is not None:
            progress.put(len(rewards))
    else:
        behaviors = _new_behaviors(cfg, seed)
    # The mission's agent: the learnt behaviors in training, the designed ones as shipped.
    by_name = {b.name: b for b in behaviors}
    everyone = [by_name.get(n) or behavior_class(n)() for n in MISSION_BEHAVIORS]
    agent = BehaviorAgent(everyone, cfg.coordinator, cfg.velocity_input)
    items = path_cycle(cfg.mission_path)
    per_episode = len(items) > 1 or RANDOM_ITEM in items
    if len(rewards) < cfg.episodes:
        env = None
        try:
            for episode in range(len(rewards), cfg.episodes):
                if env is None or per_episode:  # a new path: a new environment
                    if env is not None:
                        env.task.close()
                        env = None
                    env = make_mission_training_environment(
                        cfg, seed, episode_path(cfg.mission_path, cfg.path_seed, trial, episode)
                    )
                result = run_mission_episode(cfg, env, agent, episode_rng(seed, episode))
                rewards.append(result["reward"])
                by_behavior.append(result["by_behavior"])
                _save_behaviors(
                    behaviors,
                    folder,
                    {
                        "episode_rewards": rewards,
                        "episode_rewards_by_behavior": by_behavior,
                        "trial": trial,
                        "train_config": cfg.to_dict(),
                        "velocity_input": cfg.velocity_input,
                    },
                    cfg,
                )
                if progress is not None:
                    progress.put(1)
        finally:
            if env is not None:
                env.task.close()
    return {"seed": seed, "episode_rewards": rewards, "episode_rewards_by_behavior": by_behavior}
