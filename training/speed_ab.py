"""Training speed of two checkouts, interleaved in one session (A/B on a noisy machine).

    git worktree add ../odin-old <commit>
    .venv/bin/python training/speed_ab.py --trees ../odin-old . --pairs 8 > renders/speed_ab.json

Each round runs one training episode of ``--iterations`` periods per checkout (target following
x, camera in the loop, ``--learner``, after a warm-up episode that fills the database), each in
a fresh process with that checkout first on ``sys.path``, alternating the order of nothing but
the trees. Prints one JSON object: every round's iterations per wall and per CPU second, and
the medians and their ratios (second tree over first). Times on these machines vary by tens of
percent from run to run, so only the interleaved medians of one session are compared.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

CHILD = """
import json, sys, time
import numpy as np
import odin_mj
from odin_mj.apps import train as T
n, learner = int(sys.argv[1]), sys.argv[2]
cfg = T.TrainConfig(learner=learner, iterations=n)
env = T.make_training_environment(cfg, 0)
b = T._new_behavior(cfg, 0)
T.run_episode(cfg, env, b, np.random.default_rng(0))
t0, c0 = time.perf_counter(), time.process_time()
T.run_episode(cfg, env, b, np.random.default_rng(1))
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
print(json.dumps({"it_per_s": n / wall, "it_per_cpu_s": n / cpu, "module": odin_mj.__file__}))
"""


def run(tree: Path, iterations: int, learner: str) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(iterations), learner],
        env=env,
        cwd=tree,
        capture_output=True,
        text=True,
        check=False,
    )
    if out.returncode != 0:
        raise SystemExit(f"speed_ab: the run in {tree} failed:\n{out.stderr[-2000:]}")
    result = json.loads(out.stdout.strip().splitlines()[-1])
    if Path(result["module"]).resolve().parent.parent != tree.resolve():
        raise SystemExit(f"speed_ab: {tree} imported odin_mj from {result['module']}")
    return result


def describe(tree: Path) -> str:
    """The checkout's commit, with "+changes" when its work tree differs from it."""
    git = ["git", "-C", str(tree)]
    head = subprocess.run([*git, "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    if head.returncode != 0:
        return "not a git checkout"
    dirty = subprocess.run(
        [*git, "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True
    )
    return head.stdout.strip() + ("+changes" if dirty.stdout.strip() else "")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trees", nargs=2, type=Path, required=True, metavar=("A", "B"))
    parser.add_argument("--pairs", type=int, default=8)
    parser.add_argument("--iterations", type=int, default=600)
    parser.add_argument("--learner", default="sonql-gap")
    args = parser.parse_args(argv)
    for tree in args.trees:
        if not (tree / "odin_mj" / "__init__.py").is_file():
            parser.error(f"{tree} is not an odin-mj checkout (no odin_mj/__init__.py)")
    if args.pairs < 1 or args.iterations < 1:
        parser.error("--pairs and --iterations must be >= 1")
    labels = ("A", "B")
    rounds: dict[str, list[dict]] = {label: [] for label in labels}
    for _ in range(args.pairs):
        for label, tree in zip(labels, args.trees, strict=True):
            result = run(tree, args.iterations, args.learner)
            del result["module"]  # a path of this machine
            rounds[label].append(result)
    medians = {
        label: {k: statistics.median(r[k] for r in rs) for k in ("it_per_s", "it_per_cpu_s")}
        for label, rs in rounds.items()
    }
    a, b = medians["A"], medians["B"]
    report = {
        "trees": {label: describe(t) for label, t in zip(labels, args.trees, strict=True)},
        "learner": args.learner,
        "iterations": args.iterations,
        "pairs": args.pairs,
        "rounds": rounds,
        "medians": medians,
        "ratio_wall": b["it_per_s"] / a["it_per_s"],
        "ratio_cpu": b["it_per_cpu_s"] / a["it_per_cpu_s"],
    }
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
