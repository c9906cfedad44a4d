"""Which way each learnt behavior pushes: the wrong-sign share of every learner's greedy action.

A check of learnt weights that needs no simulation. For each DOF it sweeps the learner's state
and counts the states where the greedy action points the wrong way:

* obstacle avoidance (Table I): obstacle centre |x_o| in [0.3, 3.2] m on either side, where the
  critic punishes getting closer; the right action points away from the obstacle (sign opposite
  to x_o).
* target following (Table II): target error |x_t| in [0.5, 3] m on either side, the target
  still (v_xt = 0) and ODIN still or moving away from it (3-input learners); the right action
  points toward the target (sign of x_t). A 0 action counts as wrong.

A share of 0.5 on obstacle avoidance is a learner that pushes the same way whichever side the
obstacle is on: it learnt one side only. Learnt in the mission, obstacle avoidance only acts
near the faces the training paths bring ODIN to (docs/history.md, "Why trials lose the
target").

    python training/policy_signs.py odin_mj/weights runs/train-mission/trials/trial_*
    python training/policy_signs.py --json out.json W1 W2 ...
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from odin_mj.behavior.behaviors import (
    DOF_NAMES,
    ObstacleAvoidanceBehavior,
    TargetFollowingBehavior,
)
from odin_mj.learning.checkpoint import WeightsError

#: Obstacle centres swept (m): inside Table I's 3.2 m safe distance, both sides.
OA_CENTRES = np.concatenate([np.linspace(-3.2, -0.3, 30), np.linspace(0.3, 3.2, 30)])
#: Target errors swept (m): outside the +-0.5 m band of Table II's best reward, both sides.
TF_ERRORS = np.concatenate([np.linspace(-3.0, -0.5, 26), np.linspace(0.5, 3.0, 26)])
#: ODIN's own speed away from the target in the second sweep of a 3-input learner (m/s).
AWAY_SPEED = 0.2


def _greedy(learner, states: np.ndarray) -> np.ndarray:  # noqa: ANN001
    return np.array([learner.greedy(s) for s in states])


def obstacle_signs(behavior: ObstacleAvoidanceBehavior) -> dict[str, dict]:
    """Per DOF: the share of ``OA_CENTRES`` where the greedy action does not point away, and
    those centres."""
    out = {}
    for d, learner in behavior.learners.items():
        a = _greedy(learner, OA_CENTRES[:, None])
        wrong = np.sign(a) != -np.sign(OA_CENTRES)
        out[DOF_NAMES[d]] = {
            "wrong_share": float(wrong.mean()),
            "wrong_at_m": [round(float(c), 2) for c in OA_CENTRES[wrong]],
        }
    return out


def target_signs(behavior: TargetFollowingBehavior) -> dict[str, dict]:
    """Per DOF: the share of swept states (``TF_ERRORS``, target still, ODIN still or moving
    away) where the greedy action does not point toward the target."""
    e = TF_ERRORS
    rows = [np.column_stack([e, np.zeros_like(e)])]
    if behavior.uses_own_velocity:
        rows = [
            np.column_stack([e, np.zeros_like(e), np.zeros_like(e)]),
            np.column_stack([e, np.zeros_like(e), -np.sign(e) * AWAY_SPEED]),
        ]
    states = np.vstack(rows)
    out = {}
    for d, learner in behavior.learners.items():
        a = _greedy(learner, states)
        wrong = np.sign(a) != np.sign(states[:, 0])
        out[DOF_NAMES[d]] = {
            "wrong_share": float(wrong.mean()),
            "wrong_at_m": sorted({round(float(x), 2) for x in states[wrong, 0]}),
        }
    return out


def signs(folder: Path) -> dict[str, dict]:
    """Both behaviors' sign checks for one weights folder. ``WeightsError`` if a file is
    missing or corrupt; a behavior with one network for all DOFs is refused (it has no
    per-DOF learner to sweep)."""
    out = {}
    for cls, check in (
        (ObstacleAvoidanceBehavior, obstacle_signs),
        (TargetFollowingBehavior, target_signs),
    ):
        behavior, _ = cls.load(folder / cls.weights_file)
        if behavior.network is not None:
            raise WeightsError(f"{folder}: {cls.name} has one network per behavior, no per-DOF")
        out[cls.stored_name] = check(behavior)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("weights", type=Path, nargs="+", help="weights folders")
    p.add_argument("--json", type=Path, help="also write every share and state to this file")
    args = p.parse_args(argv)
    table = {}
    for folder in args.weights:
        try:
            table[str(folder)] = signs(folder)
        except WeightsError as exc:
            print(f"policy_signs: {exc}", file=sys.stderr)
            return 2
    print("wrong-sign share of the greedy action per DOF (x y z)")
    print(f"{'weights':<48} {'obstacle avoidance':>20} {'target following':>20}")
    for folder, row in table.items():
        cells = [
            " ".join(f"{row[b][dof]['wrong_share']:.2f}" for dof in DOF_NAMES if dof in row[b])
            for b in ("obstacle_avoidance", "target_following")
        ]
        print(f"{folder:<48} {cells[0]:>20} {cells[1]:>20}")
    if args.json is not None:
        args.json.write_text(json.dumps(table, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
