"""Learner ablation in the simulator: target following x, camera in the loop (Fig. 11 protocol).

Each row is ``sonql-wide`` (or, in the rows named gap..., ``sonql-gap``) with one or more
changes, trained for 4 trials x 10 episodes x 1000 iterations with the trial seeds of the Fig. 11
run's first four trials (so the ``baseline`` row is read from that run, ``runs/fig11-v2``).
Cells: trials with an accumulated reward >= 900 in each episode; "from e5": trials >= 900 in
every episode from the 5th on.

    .venv/bin/python training/simulator_ablation.py           # run what is missing; the table
    .venv/bin/python training/simulator_ablation.py --render  # the table of finished runs

Runs go to runs/sim_ablation/<row>/ (resumable: a finished trial is not redone); the table and
its JSON to renders/learning/sim_ablation.{md,json}; a row whose run is not on disk keeps its
committed rewards. Two rows change what the learner is fed or what it drives rather than the
learner, as data passed down through ``TrainConfig``: the alpha-beta filter's gains
(``tracker_overrides``) and the adaptive controller's reference-model time constant
(``control_overrides``).

The same grid as ``odin-mj sweep`` runs (odin_mj/apps/sweep.py), each with its own ``--out``:
every row is a cell of one of them, trained with the row's settings (a cell may spell out a
preset's own value: target_period=100), hence its trial seeds and, with today's code, its
rewards; tests/test_backends.py checks that the cells are exactly the rows.

    S="odin-mj sweep target-following --dof x --trials 4 --episodes 10"
    W="$S --learner sonql-wide"; G="$S --learner sonql-gap"
    OFF="--no-own-velocity-input --no-saturated-reset"

    $W $OFF                                                           # baseline (cell "base")
    $W $OFF --learner-set replay_priority=0.0 --learner-set updates_per_step=1   # uniform-x1
    $W $OFF --learner-set learning_rate=0.001                                    # lr1e-3
    $W $OFF --learner-set target_period=500                                      # target500
    $W $OFF --learner-set action_gap=[0.5,0.9,0.95,0.99]                # gap0.5 ... gap0.99
    $W $OFF --learner-set lr_decay_updates=10000                                 # decay10k
    $W $OFF --learner-set hidden=[[64,64]]                                       # 64x64
    $W $OFF --learner-set updates_per_step=8                                     # x8
    $W $OFF --velocity-input relative                                            # relvel
    $W $OFF --tracker-set alpha=0.8 --tracker-set beta=0.533                     # filter0.8
    $W $OFF --ground-truth --tracker-set alpha=1.0 --tracker-set beta=1.0        # gt-diff
    $W $OFF --control-set reference_tau_s=0.3                                    # tau0.3
    $G $OFF --learner-set target_period=[100,500]                    # gap, gap+target500
    $G --own-velocity-input --no-saturated-reset --learner-set target_period=[100,500]
    $G --no-own-velocity-input --saturated-reset                                 # gap+sat
    $G --own-velocity-input --saturated-reset --learner-set target_period=[100,500]
    $S --learner paper --own-velocity-input --saturated-reset                    # paper+own+sat
    $W --own-velocity-input --saturated-reset                                    # wide+own+sat

(the two target_period=[100,500] lines without a comment: gap+own and gap+own+target500,
gap+own+sat and gap+own+sat+target500). A sweep's table has this script's columns.

Two rows measured a switch no preset kept, the Expected-SARSA bootstrap ("expected" and
"gap+expected", ``bootstrap="expected"``); it was removed from the learning core after commit
d2114ff, whose script and table (renders/learning/sim_ablation.md) have them.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import odin_mj  # noqa: F401  (sets MUJOCO_GL before MuJoCo loads)

RUNS = Path("runs/sim_ablation")
OUT = Path("renders/learning")
#: The off-the-shelf reference on the same task and seeds (training/sb3_simulator.py).
SB3 = Path("renders/learning/sb3_simulator/results.json")
#: The same with the own-velocity input and the saturated reset (sb3_simulator.py --own-velocity).
SB3_OWN = Path("renders/learning/sb3_simulator_own/results.json")
TRIALS = 4
EPISODES = 10
THRESHOLD = 900.0


@dataclass(frozen=True)
class Row:
    name: str
    what: str
    train: dict[str, Any] = field(default_factory=dict)  # TrainConfig fields
    filter_gains: tuple[float, float] | None = None  # alpha-beta filter (alpha, beta)
    reference_tau_s: float | None = None  # adaptive controller's reference model
    run: str | None = None  # read from this finished run instead of training
    learner: str = "sonql-wide"  # the preset the change is made to


ROWS = [
    Row(
        "baseline",
        "sonql-wide (its Fig. 11 run, trials 0-3); sonql-gap is row gap (x2 minibatches)",
        run="runs/fig11-v2",
    ),
    Row(
        "uniform-x1",
        "uniform replay, 1 minibatch a step (the stand-in's 13/13 configuration)",
        {"learner_overrides": {"replay_priority": 0.0, "updates_per_step": 1}},
    ),
    Row(
        "lr1e-3",
        "Adam step size 0.001 (not 0.003)",
        {"learner_overrides": {"learning_rate": 0.001}},
    ),
    Row(
        "target500",
        "target network copied every 500 updates (not 100)",
        {"learner_overrides": {"target_period": 500}},
    ),
    Row(
        "gap0.5",
        "advantage learning 0.5 (wider action gap)",
        {"learner_overrides": {"action_gap": 0.5}},
    ),
    Row(
        "gap0.9",
        "advantage learning 0.9 (a 10x action gap)",
        {"learner_overrides": {"action_gap": 0.9}},
    ),
    Row(
        "gap0.95",
        "advantage learning 0.95 (a 20x action gap)",
        {"learner_overrides": {"action_gap": 0.95}},
    ),
    Row(
        "gap0.99",
        "advantage learning 0.99 (a 100x action gap)",
        {"learner_overrides": {"action_gap": 0.99}},
    ),
    Row(
        "decay10k",
        "step size / (1 + n / 10000) over the n updates",
        {"learner_overrides": {"lr_decay_updates": 10000}},
    ),
    Row("64x64", "64-64 sigmoid layers (not 32-32)", {"learner_overrides": {"hidden": [64, 64]}}),
    Row("x8", "8 minibatches a step (not 4)", {"learner_overrides": {"updates_per_step": 8}}),
    Row(
        "relvel",
        "target speed relative to the vehicle (--velocity-input relative)",
        {"velocity_input": "relative"},
    ),
    Row(
        "filter0.8",
        "alpha-beta filter alpha 0.8, beta 0.533 (not 0.5, 1/6): less lag",
        filter_gains=(0.8, 0.533),
    ),
    Row(
        "gt-diff",
        "ground-truth target position, two-point velocity (alpha = beta = 1): no estimation lag",
        {"ground_truth": True},
        filter_gains=(1.0, 1.0),
    ),
    Row(
        "tau0.3",
        "controller reference model 0.3 s (not 0.8 s): faster vehicle",
        reference_tau_s=0.3,
    ),
    # The same protocol on sonql-gap; the default, sonql-own, is the row gap+own+sat.
    Row("gap", "sonql-gap unchanged", learner="sonql-gap"),
    Row(
        "gap+own",
        "sonql-gap with the vehicle's own velocity as a third input (--own-velocity-input)",
        {"own_velocity_input": True},
        learner="sonql-gap",
    ),
    Row(
        "gap+sat",
        "sonql-gap; a target error saturated at 3 m for 10 periods re-places the vehicle "
        "(--saturated-reset)",
        {"saturated_reset": True},
        learner="sonql-gap",
    ),
    Row(
        "gap+own+sat",
        "sonql-gap with both: own-velocity input and saturated-error reset: the sonql-own "
        "preset, the default (float64 run: trials 0-3 of fig11-own to the bit)",
        {"own_velocity_input": True, "saturated_reset": True},
        learner="sonql-gap",
    ),
    Row(
        "gap+own+target500",
        "sonql-gap with the own-velocity input and the target network copied every 500 updates",
        {"own_velocity_input": True, "learner_overrides": {"target_period": 500}},
        learner="sonql-gap",
    ),
    Row(
        "gap+own+sat+target500",
        "sonql-gap with the own-velocity input, the saturated-error reset and target every 500",
        {
            "own_velocity_input": True,
            "saturated_reset": True,
            "learner_overrides": {"target_period": 500},
        },
        learner="sonql-gap",
    ),
    # Measured after the action-set pass moved to float32 (nql.py).
    Row(
        "paper+own+sat",
        "Table II's learner (--learner paper) with the own-velocity input and the saturated "
        "reset (float32)",
        {"own_velocity_input": True, "saturated_reset": True},
        learner="paper",
    ),
    Row(
        "wide+own+sat",
        "sonql-wide (no advantage learning) with the own-velocity input and the saturated "
        "reset (float32)",
        {"own_velocity_input": True, "saturated_reset": True},
    ),
    Row(
        "gap+target500",
        "sonql-gap, target network copied every 500 updates (not 100)",
        {"learner_overrides": {"target_period": 500}},
        learner="sonql-gap",
    ),
]


def _config(row: Row):
    from odin_mj.apps.trial import TrainConfig

    # The rows were defined when both switches were off unless a row turned them on.
    extra = {"own_velocity_input": False, "saturated_reset": False, **row.train}
    if row.filter_gains is not None:
        alpha, beta = row.filter_gains
        extra["tracker_overrides"] = {"alpha": alpha, "beta": beta}
    if row.reference_tau_s is not None:
        extra["control_overrides"] = {"reference_tau_s": row.reference_tau_s}
    return TrainConfig(trials=TRIALS, episodes=EPISODES, learner=row.learner, **extra)


def _trial(args: tuple[Row, int]) -> tuple[str, int, list[float]]:
    from odin_mj.apps.train import run_trial

    row, k = args
    result = run_trial(_config(row), k, RUNS / row.name)
    return row.name, k, result["episode_rewards"]


def _finished(row: Row) -> np.ndarray | None:
    """Episode rewards (trials x episodes) of a finished row, else None."""
    if row.run is not None:
        path = Path(row.run) / "convergence.json"
        if not path.exists():
            return None
        conv = json.loads(path.read_text())
        trials = conv["trials"]
        if len(trials) < conv["train_config"]["trials"]:  # still running (completion order)
            return None
        return np.array([t["episode_rewards"][:EPISODES] for t in trials[:TRIALS]], dtype=float)
    from odin_mj.learning.checkpoint import read_checkpoint

    rows = []
    for k in range(TRIALS):
        ckpt = RUNS / row.name / "trials" / f"trial_{k:02d}.ckpt"
        if not ckpt.exists():
            return None
        rewards = read_checkpoint(ckpt)["metadata"]["episode_rewards"]
        if len(rewards) < EPISODES:
            return None
        rows.append(rewards[:EPISODES])
    return np.array(rows, dtype=float)


def table_line(name: str, rewards: np.ndarray, what: str) -> str:
    """One table row from episode rewards (trials x episodes)."""
    counts = " ".join(str(int(c)) for c in (rewards >= THRESHOLD).sum(axis=0))
    from_e5 = int((rewards[:, 4:] >= THRESHOLD).all(axis=1).sum())
    return (
        f"| {name} | {counts} | {from_e5}/{len(rewards)} | {rewards[:, 4:].mean():.0f} | "
        f"{rewards[:, -1].mean():.0f} | {what} |"
    )


def table(results: list[dict]) -> str:
    head = " ".join(f"e{i + 1}" for i in range(EPISODES))
    lines = [
        f"# Learner ablation in the simulator: {TRIALS} trials x {EPISODES} episodes x 1000 "
        "iterations",
        "",
        "Target following x, camera detector in the loop, epsilon = 0.2 throughout; each row "
        "is `sonql-wide` with one change, or, for the rows named gap..., `sonql-gap` with "
        "one or more changes. The rows were measured while the learner's action-set pass ran "
        "in float64 (it runs in float32 since; nql.py), except those marked float32. The trial "
        "seeds are those of the Fig. 11 "
        "run's "
        "trials 0-3. Regenerate: `training/simulator_ablation.py`.",
        "",
        f"| row | trials >= 900, {head} | >= 900 from e5 | mean e5..e10 | mean e10 | change |",
        "|---|---|---|---|---|---|",
    ]
    for r in results:
        if r["rewards"] is None:
            lines.append(f"| {r['name']} | not run | | | | {r['what']} |")
        else:
            lines.append(table_line(r["name"], np.array(r["rewards"]), r["what"]))
    if SB3.exists():
        x = np.array([t["episode_rewards"] for t in json.loads(SB3.read_text())["trials"]])
        what = (
            "Stable-Baselines3 DQN, 64-64 ReLU, one output per action "
            "(training/sb3_simulator.py; 12-13/13 on the stand-in)"
        )
        lines.append(table_line("reference: sb3-dqn", x, what))
    if SB3_OWN.exists():
        x = np.array([t["episode_rewards"] for t in json.loads(SB3_OWN.read_text())["trials"]])
        what = "the same DQN with the own-velocity input and the saturated reset"
        lines.append(table_line("reference: sb3-dqn+own", x, what))
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--render", action="store_true", help="table from finished runs only")
    parser.add_argument("--only", nargs="*", help="row names to run (default: all)")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    rows = [r for r in ROWS if not args.only or r.name in args.only]
    if not args.render:
        jobs = [
            (r, k) for r in rows if r.run is None and _finished(r) is None for k in range(TRIALS)
        ]
        started = time.perf_counter()
        with mp.get_context("spawn").Pool(args.workers) as pool:
            for name, k, rewards in pool.imap_unordered(_trial, jobs):
                print(f"{name} trial {k}: {[round(v) for v in rewards]}", flush=True)
        print(f"{len(jobs)} trials in {time.perf_counter() - started:.0f} s")
    # Rows whose runs are not here (a fresh clone: runs/ is not committed) keep the rewards
    # of the committed table, so re-rendering never drops a measured row.
    table_json = OUT / "sim_ablation.json"
    committed = {}
    if table_json.exists():
        committed = {r["name"]: r["rewards"] for r in json.loads(table_json.read_text())["rows"]}
    results = []
    for r in ROWS:
        x = _finished(r)
        rewards = committed.get(r.name) if x is None else x.tolist()
        results.append({"name": r.name, "what": r.what, "rewards": rewards})
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "sim_ablation.json").write_text(json.dumps({"trials": TRIALS, "rows": results}))
    text = table(results)
    (OUT / "sim_ablation.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
