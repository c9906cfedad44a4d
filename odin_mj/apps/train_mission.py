"""``odin-mj train mission``: every behavior and DOF learnt at once, in the mission (the paper's
future work, section VI: "all the behaviors will be learnt at the same time").

A trial trains both behaviors from scratch, all three DOFs each, on the mission's target path
with the coordinator in the loop: every period both behaviors explore (epsilon-greedy), the
coordinator merges their responses, the merged command is applied, and every behavior learns
off-policy from that applied command (section III), whoever had control. The camera and the
sonars are in the loop as in the mission. Choices where the paper is silent:

- The task is the mission's (``FollowTask`` on ``TrainConfig.mission_path``, default the
  ``default`` path; a comma-separated list cycles its paths episode by episode, ``train-x`` /
  ``-y`` / ``-z`` naming a DOF's own training path and ``random`` a new path of the
  benchmark's generator, odin_mj.tasks.pathgen, for every episode: trial k's episode e gets
  path k * 10000 + e of ``TrainConfig.path_seed``, and the benchmark's tuning and reporting
  seeds, 1 and 2026, are refused) with target
  following's training rules: a target lost (or, with ``saturated_reset``, seen only at the
  3 m end of Table II's range) for 10 periods re-places ODIN behind it, a fresh start holds
  still for one period; each episode starts at a random time along the path. Re-placements
  end the transition, as in every training.
- The learner preset and its overrides apply to both behaviors (Table I's and Table II's
  network presets respectively); target following takes ODIN's own velocity as in
  ``odin-mj train``.
- An episode's reward (``episode_rewards``, Fig. 11's units) is the environment's: the mean
  over x, y, z of Table II's critic. ``episode_rewards_by_behavior`` adds each behavior's own
  critic per DOF, summed over the episode (obstacle avoidance: Table I's).

A trial's two weights files are written after every episode into ``trials/trial_KK/`` as one
folder swap (a new folder renamed into place), so an interrupted run resumes from its last
finished episode with both behaviors from that same episode; the folder is a weights folder:
``odin-mj mission --weights DIR/trials/trial_00``.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from odin_mj.behavior.agent import MISSION_BEHAVIORS, BehaviorAgent, learnt_behaviors
from odin_mj.behavior.base import behavior_class
from odin_mj.tasks.episode import Period, make_environment, run_periods

DOF_NAMES = ("x", "y", "z")


def _behavior_seed(trial_seed: int, index: int) -> int:
    return int(np.random.SeedSequence([trial_seed, 11, index]).generate_state(1)[0])


def _new_behaviors(cfg: Any, trial_seed: int) -> list:
    from odin_mj.apps.train import nql_config_for

    return [
        behavior_class(name)(nql_config_for(cfg, name), _behavior_seed(trial_seed, i), (0, 1, 2))
        for i, name in enumerate(learnt_behaviors())
    ]


def _load_behaviors(cfg: Any, folder: Path) -> tuple[list, dict]:
    from odin_mj.apps.train import nql_config_for

    loaded, meta = [], {}
    for name in learnt_behaviors():
        cls = behavior_class(name)
        behavior, m = cls.load(folder / cls.weights_file, expected_config=nql_config_for(cfg, name))
        loaded.append(behavior)
        meta = meta or m
    return loaded, meta


def _save_behaviors(behaviors: list, folder: Path, metadata: dict) -> None:
    """Both files into a new folder, then one rename swaps it in (see the module docstring)."""
    new, old = folder.with_name(folder.name + ".new"), folder.with_name(folder.name + ".old")
    shutil.rmtree(new, ignore_errors=True)
    new.mkdir(parents=True)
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


#: ``--mission-path`` item: a new generated path every episode, of generator seed
#: ``--path-seed`` (``TrainConfig.path_seed``, the benchmark's option of that name).
RANDOM_ITEM = "random"
#: Path index of trial k's episode e under ``random``: k * this + e (e < this).
_PATHS_PER_TRIAL = 10000
#: ``--mission-path`` items naming one DOF's own training path (odin_mj.tasks.paths.training_path).
TRAINING_PATHS = {"train-x": "x", "train-y": "y", "train-z": "z"}


def check_path_seed(seed: int) -> int:
    """The generator seed of ``random`` items. ValueError for a negative seed, or for the
    benchmark's tuning or reporting path seed, whose paths the weights are judged on and so must
    never be trained on."""
    from odin_mj.apps.benchmark import REPORTING_PATH_SEED, TUNING_PATH_SEED

    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"path seed must be an integer >= 0, got {seed!r}")
    if seed in (TUNING_PATH_SEED, REPORTING_PATH_SEED):
        raise ValueError(
            f"path seed {seed} is the benchmark's "
            f"{'tuning' if seed == TUNING_PATH_SEED else 'reporting'} set; train on another "
            "seed so that the evaluation paths stay unseen"
        )
    return int(seed)


def path_cycle(mission_path: str) -> list[str]:
    """The items of a comma-separated ``--mission-path`` (one item: a single path). Each item
    is a shipped name, a CSV, ``train-x`` / ``train-y`` / ``train-z`` (that DOF's own training
    path: the target moving along it alone) or ``random`` (a generated path); episode e trains
    on item e mod their number. ValueError for an empty item or the old ``random:SEED``."""
    items = [item.strip() for item in mission_path.split(",")]
    if any(not item for item in items):
        raise ValueError(f"mission path {mission_path!r}: an empty item")
    for item in items:
        if item.startswith(RANDOM_ITEM + ":"):
            given = item.split(":", 1)[1]
            raise ValueError(
                f"mission path {mission_path!r}: {item!r} is not a path; for a new generated "
                f"path every episode give 'random' and its generator seed in --path-seed "
                f"(--mission-path random --path-seed {given if given.isdigit() else 'SEED'}), "
                "as odin-mj benchmark takes it"
            )
    return items


def _load_item(item: str):  # noqa: ANN202
    from odin_mj.tasks.mission import load_path
    from odin_mj.tasks.paths import training_path

    return training_path(TRAINING_PATHS[item]) if item in TRAINING_PATHS else load_path(item)


def check_mission_path(mission_path: str, path_seed: int | None = None) -> None:
    """Fail now, before any training, on a bad ``--mission-path`` or ``--path-seed``
    (ValueError, or the loader's FileNotFoundError for a missing CSV)."""
    items = path_cycle(mission_path)
    if RANDOM_ITEM in items and path_seed is None:
        raise ValueError(f"mission path {mission_path!r}: 'random' needs --path-seed SEED")
    if RANDOM_ITEM not in items and path_seed is not None:
        raise ValueError(
            f"--path-seed {path_seed}: only a 'random' item of --mission-path draws paths "
            f"(got {mission_path!r})"
        )
    if path_seed is not None:
        check_path_seed(path_seed)
    for item in items:
        if item != RANDOM_ITEM:
            _load_item(item)


def episode_path(cfg: Any, trial: int, episode: int):
    """The target's path for one episode: the ``cfg.mission_path`` item for this episode
    (``path_cycle``); a ``random`` item is path ``trial * 10000 + episode`` of the generator's
    seed ``cfg.path_seed`` (odin_mj.tasks.pathgen)."""
    items = path_cycle(cfg.mission_path)
    item = items[episode % len(items)]
    if item != RANDOM_ITEM:
        return _load_item(item)
    if not 0 <= episode < _PATHS_PER_TRIAL:
        raise ValueError(f"random mission paths allow {_PATHS_PER_TRIAL} episodes a trial")
    from odin_mj.tasks.pathgen import generate_path

    return generate_path(cfg.path_seed, trial * _PATHS_PER_TRIAL + episode).path


def make_mission_training_environment(cfg: Any, seed: int, path):  # noqa: ANN001
    """The mission's task with target following's training rules (module docstring), on
    `path` (a TargetPath: ``episode_path``'s for the episode)."""
    from odin_mj.apps.train import make_training_config

    return make_environment(make_training_config(cfg), "follow", seed=seed, path=path)


def run_mission_episode(cfg: Any, env, agent: BehaviorAgent, rng: np.random.Generator) -> dict:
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


def run_mission_trial(cfg: Any, trial: int, out: Path, progress=None) -> dict:  # noqa: ANN001
    """Train trial ``trial`` of ``odin-mj train mission``, resuming from its folder."""
    from odin_mj.apps.train import _episode_rng, _trial_seed

    seed = _trial_seed(cfg, trial)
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
                        cfg, seed, episode_path(cfg, trial, episode)
                    )
                result = run_mission_episode(cfg, env, agent, _episode_rng(seed, episode))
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
                )
                if progress is not None:
                    progress.put(1)
        finally:
            if env is not None:
                env.task.close()
    return {"seed": seed, "episode_rewards": rewards, "episode_rewards_by_behavior": by_behavior}
