"""Pick one trial of a run by its tuning-set benchmark, against a reference's (e.g. the shipped
weights' on the same paths).

A trial is eligible if the target stays in view on its worst path (>= --min-visible) and it
never touches the pool. Its score is its worst ratio to the reference over free-water RMSE x, y, z
and mean command jerk; the lowest score wins. The rule was fixed before it was applied
(renders/learning/train-mission-cycle13/selection-rule.txt); the pick is then run once on the
reporting paths.

    python training/validation_pick.py --reference runs/eval/shipped/benchmark.json \
        runs/eval/trial-*/benchmark.json

``--assemble OUT`` also writes a weights folder put together learner by learner from the
eligible trials, as the separately trained weights are put together per DOF (there by the
critic, here by the tuning paths): target following's x, y and z learner each from the trial
with the lowest free-water RMSE of that DOF, obstacle avoidance from the trial with the largest
worst clearance. Each benchmark names its trial's weights folder (``settings.weights``). Run the
assembled folder on the same tuning paths and give its benchmark.json with the trials' to choose
between it and the best whole trial (renders/learning/train-mission-group/per-learner/).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from swap_learner import swap  # training/swap_learner.py

from odin_mj.behavior.behaviors import (
    DOF_NAMES,
    ObstacleAvoidanceBehavior,
    TargetFollowingBehavior,
)
from odin_mj.learning.checkpoint import WeightsError

METRICS = ("rmse_free_x", "rmse_free_y", "rmse_free_z", "mean_jerk")


def read_benchmark(path: Path, coordinator: str) -> tuple[dict, str | None]:
    """(the coordinator's summary, the weights folder it ran) of one benchmark.json."""
    try:
        data = json.loads(path.read_text())
        return data["summary"][coordinator], data.get("settings", {}).get("weights")
    except (OSError, ValueError, KeyError, AttributeError) as exc:
        raise SystemExit(
            f"{path}: not a benchmark.json with coordinator {coordinator!r} ({exc!r})"
        ) from None


def summary(path: Path, coordinator: str) -> dict:
    return read_benchmark(path, coordinator)[0]


def score(s: dict, ref: dict) -> float:
    return max(s[m] / ref[m] for m in METRICS)


def per_learner_sources(eligible: list[tuple[Path, dict, str | None]]) -> dict[str, tuple]:
    """For each target-following DOF the (benchmark, weights) with the lowest free-water RMSE of
    that DOF, and for obstacle avoidance the one with the largest worst clearance."""
    picks = {}
    for dof in DOF_NAMES:
        path, _, weights = min(eligible, key=lambda e: e[1][f"rmse_free_{dof}"])
        picks[dof] = (path, weights)
    path, _, weights = max(eligible, key=lambda e: e[1]["min_clearance_worst_m"])
    picks["obstacle_avoidance"] = (path, weights)
    return picks


def assemble(picks: dict[str, tuple], out: Path) -> None:
    """Write ``out``: the obstacle-avoidance pick's folder with target following's x, y and z
    learner each from its pick (``swap_learner.swap``). ``WeightsError`` if a folder is
    missing, a file corrupt or the learners do not fit together."""
    for path, weights in picks.values():
        if weights is None:
            raise WeightsError(f"{path}: names no weights folder (settings.weights)")
        if not Path(weights).is_dir():
            raise WeightsError(
                f"{path}: its weights folder {weights} is not there (a relative one is read "
                "from the current folder: run from the folder the benchmark ran in)"
            )
    base = Path(picks["obstacle_avoidance"][1])
    ObstacleAvoidanceBehavior.load(base / ObstacleAvoidanceBehavior.weights_file)  # must load
    tf = TargetFollowingBehavior.weights_file
    swap(base, {dof: Path(picks[dof][1]) / tf for dof in DOF_NAMES}, out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reference", type=Path, required=True, help="the reference's benchmark.json")
    p.add_argument("evals", type=Path, nargs="+", help="one benchmark.json per trial")
    p.add_argument("--coordinator", default="hybrid")
    p.add_argument("--min-visible", type=float, default=0.95)
    p.add_argument(
        "--assemble",
        type=Path,
        metavar="OUT",
        help="also write the weights put together learner by learner from the eligible trials",
    )
    args = p.parse_args(argv)
    ref = summary(args.reference, args.coordinator)
    best = None
    eligible = []
    for path in args.evals:
        s, weights = read_benchmark(path, args.coordinator)
        ok = s["visible_worst_path"] >= args.min_visible and s["collisions"] == 0
        value = score(s, ref)
        values = " ".join(f"{m}={s[m]:.3f}" for m in METRICS)
        print(f"{path}: {'eligible' if ok else 'out'} score {value:.2f} {values}")
        if ok:
            eligible.append((path, s, weights))
            if best is None or value < best[1]:
                best = (path, value)
    if best is None:
        print("no eligible trial", file=sys.stderr)
        return 1
    print(f"pick: {best[0]} (score {best[1]:.2f})")
    if args.assemble is not None:
        picks = per_learner_sources(eligible)
        try:
            assemble(picks, args.assemble)
        except WeightsError as exc:
            print(f"validation_pick: {exc}", file=sys.stderr)
            return 2
        for name, (path, weights) in picks.items():
            print(f"assembled {name}: {weights} ({path})")
        print(f"wrote {args.assemble}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
