"""Assemble the shipped weights (odin_mj/weights/) from training runs.

Per DOF, the trial with the best mean accumulated reward over its last three episodes is taken;
its learner for that DOF goes into one behavior file, with metadata naming the source run, the
trial, its seed and its rewards. The replay databases are left out (acting needs none).

    .venv/bin/python training/ship_weights.py \
        --target x=runs/fig11-own32 y=runs/own32-tf-y z=runs/own32-tf-z \
        --obstacle all=runs/gap32-oa

Without ``--obstacle`` the shipped obstacle-avoidance file is kept (rewritten without replay
databases, in the current checkpoint format; copied into an ``--out`` elsewhere). A run of one
network per behavior (``network_per="behavior"``) is given as ``all=RUN``: its best trial's
network is the behavior. The files are checkpoints in the format of
odin_mj/learning/checkpoint.py (npz + JSON header, no pickle);
training/convert_checkpoint.py rewrites older (torch) ones.

``--mission RUN`` takes both behaviors from one ``odin-mj train mission`` run instead, with the
same rule per learner: for each behavior and DOF, the trial whose learner's own critic
(``episode_rewards_by_behavior``: Table II's for target following, Table I's for obstacle
avoidance, summed over the episode) has the best mean over its last three episodes.

    .venv/bin/python training/ship_weights.py --mission runs/tm-cycle13 --out runs/w-tm
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from odin_mj.behavior.agent import WEIGHTS_DIR
from odin_mj.behavior.behaviors import ObstacleAvoidanceBehavior, TargetFollowingBehavior

DOF_INDEX = {"x": 0, "y": 1, "z": 2}


def best_trial(run: Path) -> tuple[int, dict]:
    conv = json.loads((run / "convergence.json").read_text())
    scores = [np.mean(t["episode_rewards"][-3:]) for t in conv["trials"]]
    k = int(np.argmax(scores))
    return k, conv["trials"][k]


def assemble(cls, sources: dict[str, Path], out: Path) -> dict:  # noqa: ANN001
    behavior = None
    meta: dict = {"sources": {}}
    for dof_name, run in sources.items():
        k, trial = best_trial(run)
        conv = json.loads((run / "convergence.json").read_text())
        velocity_input = conv.get("train_config", {}).get("velocity_input", "water")
        if meta.setdefault("velocity_input", velocity_input) != velocity_input:
            raise ValueError(f"{run}: trained on another velocity input than the other DOFs")
        loaded, _ = cls.load(run / "trials" / f"trial_{k:02d}.ckpt")
        source = {
            "run": str(run),
            "trial": k,
            "seed": trial["seed"],
            "episode_rewards": trial["episode_rewards"],
            "reward_reached": trial["episode_rewards"][-1],
        }
        if loaded.network is not None:  # one network for the three DOFs: the whole behavior
            if len(sources) != 1 or dof_name != "all":
                raise ValueError(f"{run}: one network for all DOFs; give it alone as all=RUN")
            behavior = loaded
            meta["sources"]["xyz"] = source
            continue
        if behavior is None:
            behavior = cls(loaded.config, loaded.seed, (0, 1, 2))
        for d in range(3) if dof_name == "all" else [DOF_INDEX[dof_name]]:
            if loaded.config != behavior.config:
                raise ValueError(f"{run}: learner config differs from the other DOFs'")
            behavior.learners[d] = loaded.learners[d]
            meta["sources"]["xyz"[d]] = source
    behavior.save(out, meta, include_replay=False)  # the databases are for resuming only
    return meta


#: Weights-file class of each behavior name of a mission run's ``episode_rewards_by_behavior``.
MISSION_BEHAVIORS = {
    "target-following": TargetFollowingBehavior,
    "obstacle-avoidance": ObstacleAvoidanceBehavior,
}


def best_mission_trials(run: Path) -> dict[str, dict[str, int]]:
    """{behavior: {dof: trial}}: per learner, the trial whose own critic has the best mean
    over its last three episodes (ties: the lowest trial)."""
    conv = json.loads((run / "convergence.json").read_text())
    if conv.get("behavior") != "mission":
        raise ValueError(f"{run}: not a train mission run (behavior {conv.get('behavior')!r})")
    if any(t is None for t in conv["trials"]):
        raise ValueError(f"{run}: unfinished trials; resume the run first")
    picks: dict[str, dict[str, int]] = {}
    for name in MISSION_BEHAVIORS:
        picks[name] = {}
        for dof in DOF_INDEX:
            scores = [
                np.mean([e[name][dof] for e in t["episode_rewards_by_behavior"][-3:]])
                for t in conv["trials"]
            ]
            picks[name][dof] = int(np.argmax(scores))
    return picks


def assemble_mission(run: Path, out: Path) -> dict:
    """Both weights files under `out` from a train mission run (``best_mission_trials``)."""
    conv = json.loads((run / "convergence.json").read_text())
    picks = best_mission_trials(run)
    for name, cls in MISSION_BEHAVIORS.items():
        behavior = None
        meta: dict = {"sources": {}, "velocity_input": conv["train_config"]["velocity_input"]}
        for dof, k in picks[name].items():
            loaded, _ = cls.load(run / "trials" / f"trial_{k:02d}" / cls.weights_file)
            if loaded.network is not None:
                raise ValueError(f"{run}: one network per behavior; pick a whole trial")
            if behavior is None:
                behavior = cls(loaded.config, loaded.seed, (0, 1, 2))
            d = DOF_INDEX[dof]
            behavior.learners[d] = loaded.learners[d]
            trial = conv["trials"][k]
            meta["sources"][dof] = {
                "run": str(run),
                "trial": k,
                "seed": trial["seed"],
                "episode_rewards": [e[name][dof] for e in trial["episode_rewards_by_behavior"]],
            }
        behavior.save(out / cls.weights_file, meta, include_replay=False)
    return picks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target", nargs="+", default=[], help="DOF=RUN (x, y, z or all)")
    parser.add_argument(
        "--obstacle", nargs="+", default=[], help="DOF=RUN (default: keep the shipped file)"
    )
    parser.add_argument(
        "--mission", default=None, help="RUN: both behaviors from one train mission run"
    )
    parser.add_argument("--out", default=str(WEIGHTS_DIR))
    args = parser.parse_args()
    if (args.mission is None) == (not args.target):
        parser.error("give --target (and optionally --obstacle), or --mission alone")
    if args.mission is not None and args.obstacle:
        parser.error("--mission gives both behaviors; drop --obstacle")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.mission is not None:
        print("trial per behavior and DOF:", assemble_mission(Path(args.mission), out))
        return

    def pairs(items: list[str]) -> dict[str, Path]:
        return {k: Path(v) for k, v in (item.split("=", 1) for item in items)}

    for cls, items in (
        (TargetFollowingBehavior, args.target),
        (ObstacleAvoidanceBehavior, args.obstacle),
    ):
        name = cls.weights_file
        if not items:
            # Kept as shipped (copied from the shipped folder into another --out); rewritten
            # without replay databases if it still has them.
            kept, meta = cls.load(out / name if (out / name).exists() else WEIGHTS_DIR / name)
            kept.save(out / name, meta, include_replay=False)
            print(name, "kept as shipped")
            continue
        meta = assemble(cls, pairs(items), out / name)
        print(
            name,
            {
                d: (m["run"], m["trial"], round(m["reward_reached"]))
                for d, m in meta["sources"].items()
            },
        )


if __name__ == "__main__":
    main()
