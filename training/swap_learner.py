"""A weights folder with one DOF's target-following learner taken from another checkpoint.

Isolates one learner in a mission evaluation: e.g. the x learner of a ``train mission`` trial
(or of a ``train target-following --dof x`` trial) with every other learner from the shipped
weights (docs/results/train-mission.md):

    python training/swap_learner.py --dof x --out runs/w-mission-x \\
        --source runs/train-mission/trials/trial_00/target_following.ckpt
    odin-mj benchmark --paths random:10 --path-seed 1 --coordinators hybrid \\
        --weights runs/w-mission-x

The source's learner must have the base's config (the same network and inputs); its replay
database is left out, as in the shipped files.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from odin_mj.behavior.agent import WEIGHTS_DIR
from odin_mj.behavior.behaviors import DOF_NAMES, TargetFollowingBehavior
from odin_mj.learning.checkpoint import WeightsError


def swap(base: Path, sources: dict[str, Path], out: Path) -> None:
    """Write ``out``: ``base``'s weights with target following's learner of each DOF in
    ``sources`` ({dof: target_following.ckpt}) taken from that file; ``WeightsError`` if a file
    is missing or corrupt or the learners do not fit."""
    cls = TargetFollowingBehavior
    if out.resolve() == base.resolve():
        raise WeightsError(f"{out}: the output folder must not be the base folder")
    behavior, meta = cls.load(base / cls.weights_file)
    for dof, source in sources.items():
        d = DOF_NAMES.index(dof)
        donor, _ = cls.load(source)  # WeightsError names a file of another behavior
        if d not in donor.learners or d not in behavior.learners:
            raise WeightsError(f"{source} or {base}: no {dof} learner (one network per behavior?)")
        if donor.config != behavior.config:
            raise WeightsError(f"{source}: its learner config differs from {base}'s")
        behavior.learners[d] = donor.learners[d]
        meta[f"{dof}_from"] = str(source)
    out.mkdir(parents=True, exist_ok=True)
    for other in base.glob("*.ckpt"):
        if other.name != cls.weights_file:
            shutil.copyfile(other, out / other.name)
    behavior.save(out / cls.weights_file, meta, False)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", type=Path, required=True, help="target_following.ckpt")
    parser.add_argument("--dof", choices=DOF_NAMES, required=True)
    parser.add_argument("--base", type=Path, default=Path(WEIGHTS_DIR), help="weights folder")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    try:
        swap(args.base, {args.dof: args.source}, args.out)
    except WeightsError as exc:
        print(f"swap_learner: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
