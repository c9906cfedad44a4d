"""The target paths of ``odin-mj train mission`` (``TrainConfig.mission_path`` and ``path_seed``).

``--mission-path`` is a comma-separated list of items cycled episode by episode: a shipped
path's name, a CSV, ``train-x`` / ``train-y`` / ``train-z`` (that DOF's own training path) or
``random`` (a new path of the benchmark's generator, odin_mj.tasks.pathgen, every episode: trial
k's episode e gets path k * 10000 + e of ``--path-seed``). The benchmark's tuning and reporting
path seeds, 1 and 2026, are refused: the weights are judged on those paths. The spec
(odin_mj.apps.trial) checks a run's paths with these functions before any work; the mission
trial (odin_mj.apps.train_mission) loads each episode's path with them.
"""

from __future__ import annotations

import numpy as np

from odin_mj.apps.benchmark import REPORTING_PATH_SEED, TUNING_PATH_SEED
from odin_mj.tasks.mission import load_path
from odin_mj.tasks.pathgen import generate_path
from odin_mj.tasks.paths import training_path

#: ``--mission-path`` item: a new generated path every episode, of generator seed
#: ``--path-seed`` (``TrainConfig.path_seed``, the benchmark's option of that name).
RANDOM_ITEM = "random"
#: Path index of trial k's episode e under ``random``: k * this + e (e < this).
PATHS_PER_TRIAL = 10000
#: ``--mission-path`` items naming one DOF's own training path (odin_mj.tasks.paths.training_path).
TRAINING_PATHS = {"train-x": "x", "train-y": "y", "train-z": "z"}


def check_path_seed(seed: int) -> int:
    """The generator seed of ``random`` items. ValueError for a negative seed, or for the
    benchmark's tuning or reporting path seed, whose paths the weights are judged on and so must
    never be trained on."""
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


def episode_path(mission_path: str, path_seed: int | None, trial: int, episode: int):  # noqa: ANN201
    """The target's path for one episode: the ``mission_path`` item for this episode
    (``path_cycle``); a ``random`` item is path ``trial * 10000 + episode`` of the generator's
    seed ``path_seed`` (odin_mj.tasks.pathgen)."""
    items = path_cycle(mission_path)
    item = items[episode % len(items)]
    if item != RANDOM_ITEM:
        return _load_item(item)
    if not 0 <= episode < PATHS_PER_TRIAL:
        raise ValueError(f"random mission paths allow {PATHS_PER_TRIAL} episodes a trial")
    return generate_path(path_seed, trial * PATHS_PER_TRIAL + episode).path
