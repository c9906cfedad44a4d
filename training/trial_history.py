"""Rerun one trial of a training run episode by episode, keeping its checkpoint after every
episode, and print what its learners' networks look like at each: the data for diagnosing a
trial that collapses (docs/history.md, "Table II's network").

    python training/trial_history.py --run renders/learning/fig11-table2-recycle --trial 2 \
        --out runs/history-s0t2

The run's settings come from its convergence.json (``train_config``), so the rerun is the
trial itself, bitwise (its rewards are printed beside the run's). Per checkpoint and DOF,
over the newest ``--samples`` database samples: updates and recycled units so far, each
hidden layer's mean slope and relative output deviation per unit, the mean spread of Q over
the action set (``NeuralQLearner.unit_statistics``, what recycling tests), the share of states
whose greedy action is an end of the action set, and the output layer's |weights|.
``--diagnose-only`` skips the rerun and reads ``OUT/kept/ep*.ckpt``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import numpy as np

from odin_mj.apps.train import run_trial
from odin_mj.apps.trial import TrainConfig
from odin_mj.learning.checkpoint import read_checkpoint
from odin_mj.learning.learner import NeuralQLearner


def rerun(run: Path, trial: int, out: Path) -> list[Path]:
    conv = json.loads((run / "convergence.json").read_text())
    cfg = TrainConfig(**conv["train_config"])
    if not 0 <= trial < cfg.trials:
        raise SystemExit(f"{run} has trials 0-{cfg.trials - 1}, not {trial}")
    if cfg.behavior == "mission":
        raise SystemExit("train mission runs keep one folder per trial; not supported here")
    reference = (conv["trials"][trial] or {}).get("episode_rewards", [])
    kept = out / "kept"
    kept.mkdir(parents=True, exist_ok=True)
    paths = []
    for e in range(1, cfg.episodes + 1):
        result = run_trial(TrainConfig(**{**cfg.to_dict(), "episodes": e}), trial, out)
        path = kept / f"ep{e:02d}.ckpt"
        shutil.copy(out / "trials" / f"trial_{trial:02d}.ckpt", path)
        paths.append(path)
        ref = reference[e - 1] if e <= len(reference) else None
        print(f"episode {e}: reward {result['episode_rewards'][-1]:.0f} (run: {ref})", flush=True)
    return paths


def describe(learner: NeuralQLearner, samples: int) -> dict:
    try:
        stats = learner.unit_statistics(samples)
    except ValueError as exc:
        raise SystemExit(f"the checkpoint has no replay database to look at ({exc})") from None
    rp = learner.replay
    greedy = learner.actions[learner.q_all(rp.states[rp.newest(samples)]).argmax(axis=1)]
    return {
        "updates": learner.n_updates,
        "recycled": learner.n_recycled,
        "slope": [np.round(x, 3).tolist() for x in stats["slope"]],
        "deviation": [np.round(x, 3).tolist() for x in stats["deviation"]],
        "q_spread": round(stats["q_spread"], 3),
        "greedy_at_an_end": round(float(np.isin(greedy, learner.actions[[0, -1]]).mean()), 2),
        "output_weights": np.round(np.abs(learner.params[-2]).ravel(), 2).tolist(),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", type=Path, help="a training run's folder (its convergence.json)")
    p.add_argument("--trial", type=int, default=0)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--samples", type=int, default=1000)
    p.add_argument("--diagnose-only", action="store_true")
    args = p.parse_args(argv)
    if args.diagnose_only:
        paths = sorted((args.out / "kept").glob("ep*.ckpt"))
        if not paths:
            raise SystemExit(f"no {args.out / 'kept'}/ep*.ckpt")
    else:
        if args.run is None:
            p.error("--run is required unless --diagnose-only")
        paths = rerun(args.run, args.trial, args.out)
    for path in paths:
        payload = read_checkpoint(path)
        for dof, data in payload["learners"].items():
            if data is None:
                continue
            info = describe(NeuralQLearner.from_checkpoint(data), args.samples)
            print(path.stem, dof, json.dumps(info), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
