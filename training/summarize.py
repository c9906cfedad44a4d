"""Ablation table of simulator training runs: configuration -> trials >= 900 per episode.

.venv/bin/python training/summarize.py runs/fig11 runs/fig11-paper [...] > table.md
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from odin_mj.sim.files import MAX_CONVERGENCE_BYTES, read_json


def row(run: Path) -> str:
    conv = read_json(run / "convergence.json", MAX_CONVERGENCE_BYTES, "convergence file")
    rewards = np.array([t["episode_rewards"] for t in conv["trials"]], dtype=float)
    cfg = conv["train_config"]
    name = cfg["learner"]
    # The target-following switches (None in runs older than their defaults: the preset's).
    switches = (("own_velocity_input", "own velocity"), ("saturated_reset", "sat. reset"))
    for key, label in switches if conv["behavior"] in ("target-following", "mission") else ():
        if cfg.get(key) is not None:
            name += f" {'+' if cfg[key] else '-'}{label}"
    for key, value in sorted(cfg.get("learner_overrides", {}).items()):
        name += f" {key}={json.dumps(value)}"
    name += " ground truth" if cfg["ground_truth"] else " camera"
    counts = " ".join(str(int(c)) for c in (rewards >= 900).sum(axis=0))
    wall = conv.get("wall_time_s", float("nan"))
    return (
        f"| {name} ({conv['behavior']} {conv['dof']}, {rewards.shape[0]} trials; {run.name}) "
        f"| {counts} | {int((rewards[:, 4:] >= 900).all(axis=1).sum())}/{len(rewards)} "
        f"| {rewards[:, -1].mean():.0f} | {wall / 60:.1f} min |"
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders with a convergence.json")
    args = parser.parse_args(argv)
    missing = [str(run) for run in args.runs if not (run / "convergence.json").is_file()]
    if missing:
        parser.error(f"no convergence.json in {', '.join(missing)}")
    try:  # every file read and its schema checked before the table starts
        rows = [row(run) for run in args.runs]
    except ValueError as exc:  # FileRejected: not a regular file, too large, not an object
        parser.error(str(exc))
    except (KeyError, TypeError, IndexError) as exc:  # an object of another schema
        parser.error(f"not a convergence.json of `odin-mj train` ({type(exc).__name__}: {exc})")
    print(
        "| configuration | trials >= 900, e1..e10 | >= 900 from e5 | mean at last episode "
        "| wall time |"
    )
    print("|---|---|---|---|---|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
