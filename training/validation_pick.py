"""Pick one trial of a run by its tuning-set benchmark, against a reference's (e.g. the shipped
weights' on the same paths).

A trial is eligible if the target stays in view on its worst path (>= --min-visible) and it
never touches the pool. Its score is its worst ratio to the reference over free-water RMSE x, y, z
and mean command jerk; the lowest score wins. The rule was fixed before it was applied
(renders/learning/train-mission-cycle13/selection-rule.txt); the pick is then run once on the
reporting paths.

    python training/validation_pick.py --reference runs/eval/shipped/benchmark.json \
        runs/eval/trial-*/benchmark.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

METRICS = ("rmse_free_x", "rmse_free_y", "rmse_free_z", "mean_jerk")


def summary(path: Path, coordinator: str) -> dict:
    try:
        return json.loads(path.read_text())["summary"][coordinator]
    except (OSError, ValueError, KeyError) as exc:
        raise SystemExit(
            f"{path}: not a benchmark.json with coordinator {coordinator!r} ({exc!r})"
        ) from None


def score(s: dict, ref: dict) -> float:
    return max(s[m] / ref[m] for m in METRICS)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reference", type=Path, required=True, help="the reference's benchmark.json")
    p.add_argument("evals", type=Path, nargs="+", help="one benchmark.json per trial")
    p.add_argument("--coordinator", default="hybrid")
    p.add_argument("--min-visible", type=float, default=0.95)
    args = p.parse_args(argv)
    ref = summary(args.reference, args.coordinator)
    best = None
    for path in args.evals:
        s = summary(path, args.coordinator)
        eligible = s["visible_worst_path"] >= args.min_visible and s["collisions"] == 0
        value = score(s, ref)
        values = " ".join(f"{m}={s[m]:.3f}" for m in METRICS)
        print(f"{path}: {'eligible' if eligible else 'out'} score {value:.2f} {values}")
        if eligible and (best is None or value < best[1]):
            best = (path, value)
    if best is None:
        print("no eligible trial", file=sys.stderr)
        return 1
    print(f"pick: {best[0]} (score {best[1]:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
