"""Ablation of neural Q-learning on the 1-D target-following stand-in (Fig. 11's protocol).

Each configuration runs 13 learning trials of 10 episodes x 1000 iterations (section V, Fig. 11)
on ``standin.TargetFollowing1D`` and reports, per episode, how many trials accumulated
a reward >= 900, and the mean reward. One process, one thread.

    python training/standin_ablation.py                    # everything, ~15 min on one core
    python training/standin_ablation.py --only paper sonql --trials 3
    python training/standin_ablation.py --time-one paper   # time one configuration first

Writes runs/standin_ablation/results.json (raw per-trial rewards, resolved configs, wall
times) and runs/standin_ablation/results.md (the table), rewritten after every configuration
so partial results can be read while it runs.

The rows db2000-nearest (nearest-sample replacement), db10000-doubleq (double Q with a Polyak
target), db10000-tanh (tanh units) and db10000-per-tdclip (TD clipping) measured switches that
no preset kept; they were removed from the learning core after commit d2114ff, which runs them.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from standin import StandinConfig, proportional_policy, run_policy, run_trial
from tqdm import tqdm

from odin_mj.learning.config import NQLConfig

torch.set_num_threads(1)

OUT = Path("runs/standin_ablation")
THRESHOLD = 900.0


@dataclass(frozen=True)
class Case:
    """One ablation row: learner overrides on the paper preset and stand-in overrides."""

    name: str
    what: str
    learner: dict[str, Any] = field(default_factory=dict)
    env: dict[str, Any] = field(default_factory=dict)
    policy: bool = False  # the hand-written PD reference instead of a learner


# The stand-in default is on_lost="none" (an online robot: nothing is reset when the target
# leaves the [-3, 3] m range) and the relative velocity input; the paper rows use the target's
# absolute velocity, Table II's "target velocity estimation".
ABS = {"velocity": "absolute"}
SCALED_REL = {"input_scaling": True}
SONQL_SGD = {**SCALED_REL, "replay_size": 2000, "replay_batch": 32}
SONQL_TGT = {**SONQL_SGD, "target_period": 100}
ADAM = {**SONQL_TGT, "optimizer": "adam", "learning_rate": 0.003}
BIG_DB = {**ADAM, "replay_size": 10000}

CASES = [
    Case("paper", "Table II exact: online SGD, raw inputs, absolute target velocity", {}, ABS),
    Case("scaling", "paper + input scaling", {"input_scaling": True}, ABS),
    Case("relvel", "paper + relative velocity input", {}),
    Case("scaling+relvel", "paper + input scaling + relative velocity", SCALED_REL),
    Case("+sonql2000", "... + SONQL database 2000, minibatch 32 (SGD, alpha)", SONQL_SGD),
    Case("+target100", "... + target network copied every 100 updates", SONQL_TGT),
    Case("+adam", "... + Adam lr 0.003 instead of SGD", ADAM),
    Case("+db10000", "... + database 10000 (keeps the whole trial)", BIG_DB),
    Case("db10000-absvel", "+db10000 with the absolute velocity input", BIG_DB, ABS),
    Case("db10000-res11", "+db10000, 11 actions (0.2 = 1/15 m/s)", {**BIG_DB, "n_actions": 11}),
    Case("db10000-res41", "+db10000, 41 actions (0.05 = 1/60 m/s)", {**BIG_DB, "n_actions": 41}),
    Case("db10000-gap0.5", "+db10000, advantage learning 0.5", {**BIG_DB, "action_gap": 0.5}),
    Case("db10000-lr0.001", "+db10000, Adam lr 0.001", {**BIG_DB, "learning_rate": 0.001}),
    Case(
        "db10000-gap0.5-x4",
        "+db10000, advantage learning 0.5, 4 minibatches per step",
        {**BIG_DB, "action_gap": 0.5, "updates_per_step": 4},
    ),
    Case("db10000-per", "+db10000, prioritised replay 0.6", {**BIG_DB, "replay_priority": 0.6}),
    Case(
        "db10000-per-x4",
        "+db10000, prioritised replay 0.6, 4 minibatches per step",
        {**BIG_DB, "replay_priority": 0.6, "updates_per_step": 4},
    ),
    Case(
        "db10000-per-x4-gap0.5",
        "+db10000, prioritised replay 0.6, 4 minibatches per step, advantage learning 0.5",
        {**BIG_DB, "replay_priority": 0.6, "updates_per_step": 4, "action_gap": 0.5},
    ),
    Case("paper-clamp", "paper, error clamped at 3 m when lost", {}, {**ABS, "on_lost": "clamp"}),
    Case("db10000-clamp", "+db10000, error clamped at 3 m when lost", BIG_DB, {"on_lost": "clamp"}),
    Case(
        "ref-32x32",
        "reference, NOT small: +db10000 with 32-32 hidden",
        {**BIG_DB, "hidden": (32, 32)},
    ),
    Case("ref-pd", "reference: hand-written PD law with epsilon = 0.2", {}, {}, policy=True),
]


def run_case(case: Case, trials: int, episodes: int) -> dict[str, Any]:
    """All trials of one case: rewards (trials x episodes) and the resolved configs."""
    env = StandinConfig(**case.env)
    learner = NQLConfig.paper(**case.learner)
    start = time.perf_counter()
    rewards = []
    for seed in tqdm(range(trials), desc=case.name, leave=False):
        if case.policy:
            rewards.append(run_policy(proportional_policy, env, seed=seed, episodes=episodes))
        else:
            rewards.append(run_trial(learner, env, seed=seed, episodes=episodes))
    r = np.array(rewards)
    return {
        "name": case.name,
        "what": case.what,
        "learner_config": None if case.policy else learner.to_dict(),
        "env_config": env.to_dict(),
        "rewards": r.tolist(),
        "trials_ge_900": (r >= THRESHOLD).sum(axis=0).tolist(),
        "mean": r.mean(axis=0).round(1).tolist(),
        "wall_s": round(time.perf_counter() - start, 1),
    }


def markdown(results: list[dict[str, Any]], trials: int, episodes: int) -> str:
    head = " | ".join(f"e{i + 1}" for i in range(episodes))
    lines = [
        f"# Stand-in ablation: {trials} trials x {episodes} episodes x 1000 iterations",
        "",
        f"Cells e1..e{episodes}: trials with accumulated reward >= 900 in that episode "
        f"(of {trials}). Exploration epsilon = 0.2 throughout, as while learning.",
        "",
        "Stand-in (odin_mj/standin.py) unless a row says otherwise: target speed piecewise "
        "constant over 10-40 s segments in [-0.2, 0.2] m/s, vehicle velocity lag 1.5 s, "
        "relative velocity input, every episode starts at e = 0, nothing reset when the "
        "target leaves the 3 m range (on_lost = none). All learner rows but ref-32x32 use "
        "the paper's 3-4-2-1 network. `NQLConfig.sonql()` is the row db10000-per-x4.",
        "",
        f"| configuration | {head} | mean e5 | mean e{episodes} | wall s | what |",
        "|---" * (episodes + 5) + "|",
    ]
    for res in results:
        counts = " | ".join(str(c) for c in res["trials_ge_900"])
        m5 = res["mean"][min(4, episodes - 1)]
        lines.append(
            f"| {res['name']} | {counts} | {m5:.0f} | {res['mean'][-1]:.0f} | "
            f"{res['wall_s']:.0f} | {res['what']} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trials", type=int, default=13)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--only", nargs="*", help="case names to run (default: all)")
    parser.add_argument("--time-one", metavar="CASE", help="time one trial of CASE and exit")
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument(
        "--render", action="store_true", help="only rewrite results.md from results.json"
    )
    parser.add_argument(
        "--append", action="store_true", help="add to / replace rows of an existing results.json"
    )
    args = parser.parse_args()
    by_name = {c.name: c for c in CASES}
    if args.time_one:
        res = run_case(by_name[args.time_one], 1, args.episodes)
        print(f"{args.time_one}: {res['wall_s']} s per trial, rewards {res['rewards'][0]}")
        return
    if args.render:
        old = json.loads((args.out / "results.json").read_text())
        text = markdown(old["results"], old["trials"], old["episodes"])
        (args.out / "results.md").write_text(text)
        return
    cases = [by_name[n] for n in args.only] if args.only else CASES
    args.out.mkdir(parents=True, exist_ok=True)
    results: list[dict[str, Any]] = []
    previous_wall = 0.0
    if args.append and (args.out / "results.json").exists():
        old = json.loads((args.out / "results.json").read_text())
        results = [r for r in old["results"] if r["name"] not in {c.name for c in cases}]
        previous_wall = old["total_wall_s"]
    order = {c.name: i for i, c in enumerate(CASES)}
    started = time.perf_counter()
    for case in tqdm(cases, desc="ablation"):
        last = run_case(case, args.trials, args.episodes)
        results.append(last)
        results.sort(key=lambda r: order.get(r["name"], len(order)))
        summary = {
            "trials": args.trials,
            "episodes": args.episodes,
            "threshold": THRESHOLD,
            "total_wall_s": round(previous_wall + time.perf_counter() - started, 1),
            "results": results,
        }
        (args.out / "results.json").write_text(json.dumps(summary, indent=1))
        (args.out / "results.md").write_text(markdown(results, args.trials, args.episodes))
        tqdm.write(
            f"{last['name']}: >=900 {last['trials_ge_900']} mean e10 {last['mean'][-1]:.0f} "
            f"({last['wall_s']:.0f} s)"
        )


if __name__ == "__main__":
    main()
