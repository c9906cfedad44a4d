"""Learner presets: named ``NQLConfig`` recipes (learner settings only, no task settings).

Each preset maps a behavior's Table preset ("target_following": Table II, "obstacle_avoidance":
Table I) and field overrides to a full ``NQLConfig``. The CLI's ``--learner`` choices are
``LEARNER_PRESETS``'s keys; ``register_learner`` adds one.

- ``paper``: Tables I-II exactly (3-4-2-1 / 2-5-3-1 sigmoid nets, online SGD, alpha 0.1,
  gamma 0.9, epsilon 0.2).
- ``sonql``: the SONQL improvements (a replayed database, a target network, Adam, input
  scaling: ``NQLConfig.sonql``) on the paper's small networks (the best measured on the 1-D
  stand-in, training/standin_ablation.py).
- ``sonql-wide``: ``sonql`` on 32-32 sigmoid layers (the stand-in showed the small networks,
  not the algorithm, limit the learning there: 13/13 trials >= 900 from episode 6).
- ``sonql-gap`` (the default for obstacle avoidance and ``train mission``): ``sonql-wide``
  with advantage learning 0.95 (the best change to the learner itself in the simulator
  ablation, 909 against 846) and 2 minibatches a step instead of 4 (the same learning at half
  the cost).
- ``sonql-sgd``: Tables I-II's networks and the paper's SGD (alpha 0.1, unscaled inputs) with a
  replayed database of 10000 samples (4 minibatches of 32 a step), a target network copied
  every 100 updates and advantage learning 0.5: the best recipe for Table II's 4-2 network
  measured on the tuning seed (docs/history.md, "Table II's network"). Adam, input scaling,
  tanh units, prioritised or nearest-sample replay, TD clipping and a gap of 0.9 or 0.95 each
  did worse on the 4-2 network there (the switches no preset kept were removed from the core
  after commit d2114ff: ``config.REMOVED_FIELDS``).
- ``sonql-recycle``: ``sonql-sgd`` with its dormant hidden units recycled every 100 updates
  (``NQLConfig.recycle_period``: the trials of the 4-2 network that never learnt had both
  second-layer units saturated) and the step size halved after 20000 updates (5 episodes).
  The best recipe for Table II's network measured in the second round on the tuning seed
  (9 of 10 trials >= 900 from episode 5 against 7 of 8 for ``sonql-sgd`` over 6 episodes;
  renders/learning/table2-tuning/README.md, round 3). On seed 0 it does better than
  ``sonql-sgd`` (10/13 from episode 5, mean 948, against 8/13 and 794); on seeds 1 and 2,
  10/13 and 9/13, short of most trials >= 900 from episode 5 (docs/history.md).
- ``sonql-sat`` (the default for target following): ``sonql-sgd`` with a penalty on
  saturated hidden units (``NQLConfig.saturation_penalty`` 0.01 beyond pre-activations of
  +-3): the units are pulled back towards the zone where the paper initialises them, smoothly,
  instead of being renewed once lost (``sonql-recycle``). Tuned on seed 100 only (8 of 8
  trials >= 900 from episode 5, mean 967; renders/learning/table2-tuning/README.md, round 6),
  reported on seeds 0, 1 and 2 (docs/results/learning.md).
- ``sonql-mirror``: ``sonql-gap`` with every network mirror-symmetric along its DOF
  (``NQLConfig.mirror_symmetric``: Q(s, a) = Q(-s, -a)). The recipe of ``train mission`` on
  which no trial of three seeds declared before running lost the target
  (docs/results/train-mission.md); identical to ``--learner sonql-gap --learner-set
  mirror_symmetric=true``, which seeds 6 and 7 used (seed 8 used the preset).

Whether target following takes ODIN's own velocity as a third input, and whether a saturated
target error re-places the vehicle, are training settings (``TrainConfig``), not presets.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from odin_mj.learning.config import NQLConfig, json_fields

__all__ = [
    "DEFAULT_LEARNERS",
    "LEARNER_PRESETS",
    "default_learner",
    "learner_config",
    "register_learner",
]

WIDE_HIDDEN = (32, 32)
#: What "sonql-gap" changes in "sonql-wide" (NQLConfig fields).
GAP_OVERRIDES = {"action_gap": 0.95, "updates_per_step": 2}

#: What "sonql-sgd" adds to "paper" (NQLConfig fields).
SGD_REPLAY = {"replay_size": 10000, "updates_per_step": 4, "target_period": 100, "action_gap": 0.5}
#: What "sonql-recycle" adds to "sonql-sgd".
RECYCLE = {"recycle_period": 100, "lr_decay_updates": 20000}

#: What "sonql-sat" adds to "sonql-sgd": the penalty on saturated hidden units.
SATURATION = {"saturation_penalty": 0.01, "saturation_margin": 3.0}

#: name -> f(table_preset, **overrides) -> NQLConfig.
LEARNER_PRESETS: dict[str, Callable[..., NQLConfig]] = {
    "sonql-gap": lambda table, **o: NQLConfig.sonql(
        table, **{"hidden": WIDE_HIDDEN, **GAP_OVERRIDES, **o}
    ),
    "sonql-mirror": lambda table, **o: NQLConfig.sonql(
        table, **{"hidden": WIDE_HIDDEN, **GAP_OVERRIDES, "mirror_symmetric": True, **o}
    ),
    "sonql-wide": lambda table, **o: NQLConfig.sonql(table, **{"hidden": WIDE_HIDDEN, **o}),
    "sonql": lambda table, **o: NQLConfig.sonql(table, **o),
    "sonql-sgd": lambda table, **o: NQLConfig.paper(table, **{**SGD_REPLAY, **o}),
    "sonql-recycle": lambda table, **o: NQLConfig.paper(table, **{**SGD_REPLAY, **RECYCLE, **o}),
    "sonql-sat": lambda table, **o: NQLConfig.paper(table, **{**SGD_REPLAY, **SATURATION, **o}),
    "paper": lambda table, **o: NQLConfig.paper(table, **o),
}
#: The default learner of each trainable behavior (``odin-mj train``'s first argument). Target
#: following learns on Table II's own 4-2 network (``sonql-sat``: Fig. 11's most trials >= 900
#: from episode 5 met on seeds 0, 1 and 2, docs/results/learning.md). Obstacle avoidance and
#: ``train mission`` keep ``sonql-gap``, the recipe their runs and the shipped weights were
#: measured with: ``sonql-sat`` has not been run on Table I's 5-3 network nor in the mission.
DEFAULT_LEARNERS = {
    "target-following": "sonql-sat",
    "obstacle-avoidance": "sonql-gap",
    "mission": "sonql-gap",
}


def default_learner(behavior: str) -> str:
    """The learner preset ``odin-mj train BEHAVIOR`` uses without ``--learner``."""
    try:
        return DEFAULT_LEARNERS[behavior]
    except KeyError:
        raise ValueError(
            f"no default learner for {behavior!r}; behaviors: {sorted(DEFAULT_LEARNERS)}"
        ) from None


def register_learner(name: str, factory: Callable[..., NQLConfig]) -> None:
    """Add a preset: ``factory(table_preset, **overrides) -> NQLConfig``."""
    if name in LEARNER_PRESETS:
        raise ValueError(f"a learner preset named {name!r} exists already")
    LEARNER_PRESETS[name] = factory


def learner_config(name: str, table: str, **overrides: Any) -> NQLConfig:
    """The preset ``name`` for Table preset ``table`` ("target_following": Table II,
    "obstacle_avoidance": Table I) with ``overrides``: NQLConfig fields, as Python or JSON
    values (lists for tuples, ``config.json_fields``). ``ValueError`` naming an unknown preset,
    Table preset or field, a removed field or an invalid value (``NQLConfig``'s checks)."""
    try:
        factory = LEARNER_PRESETS[name]
    except KeyError:
        raise ValueError(
            f"unknown learner {name!r}; choose from {sorted(LEARNER_PRESETS)}"
        ) from None
    return factory(table, **json_fields(overrides))
