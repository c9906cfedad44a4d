"""Whether a change is bitwise-neutral: the same short runs in two checkouts, outputs compared.

    git worktree add ../odin-old <commit>
    .venv/bin/python training/bitwise_ab.py --trees ../odin-old .

Each checkout runs, with itself first on ``sys.path``: target following x (one trial, 2 x 300
iterations, camera in the loop), obstacle avoidance y (300 iterations, group saturation), a
60 s mission with a random current, a failed thruster, realistic sensors and group saturation,
a 40 s schema mission, and a half-hour soak (random set-points and faults; it reaches the
surface). Every JSON file they write is compared with its timing fields dropped (wall times,
real-time factors, memory), every other file byte for byte (the figures' PNGs aside). Prints
one JSON object (the files that differ or are missing) and exits 1 if any does. A speed change
that is meant to leave the numbers alone should pass this before its speed is measured
(training/speed_ab.py).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

#: The runs, as `odin-mj` arguments; "{out}" is the run's output folder.
RUNS = {
    "tf": "train target-following --dof x --trials 1 --episodes 2 --iterations 300 --seed 3 "
    "--workers 1 --out {out}",
    "oa": "train obstacle-avoidance --dof y --trials 1 --episodes 1 --iterations 300 --seed 4 "
    "--workers 1 --thrust-saturation group --out {out}",
    "m1": "mission --seconds 60 --no-video --current-random 0.05 --fail-thruster 3 "
    "--thrust-saturation group --realistic-sensors --seed 5 --out {out}",
    "m2": "mission --seconds 40 --no-video --coordinator schema --out {out}",
}
SOAK = "soak --hours 0.5 --seed 2 --json --no-progress"

#: Keys whose values are times or memory of the run, not its results.
TIMING_KEYS = {"wall_time_s", "realtime_factor", "peak_rss_mb", "rss_start_mb", "rss_end_mb"}


def _without_timing(obj: object) -> object:
    if isinstance(obj, dict):
        return {k: _without_timing(v) for k, v in obj.items() if k not in TIMING_KEYS}
    if isinstance(obj, list):
        return [_without_timing(v) for v in obj]
    return obj


def run_tree(tree: Path, out: Path) -> None:
    """Every run of the module docstring with `tree`'s odin_mj, outputs under `out`."""
    env = {**os.environ, "PYTHONPATH": str(tree.resolve()), "MUJOCO_GL": "egl"}
    check = [sys.executable, "-c", "import odin_mj; print(odin_mj.__file__)"]
    module = subprocess.run(check, env=env, cwd=tree, capture_output=True, text=True, check=True)
    if not Path(module.stdout.strip()).resolve().is_relative_to(tree.resolve()):
        raise SystemExit(f"{tree}: odin_mj imports from {module.stdout.strip()}, not the tree")
    cli = [sys.executable, "-m", "odin_mj.apps.cli"]
    for name, args in RUNS.items():
        cmd = cli + args.format(out=out / name).split()
        subprocess.run(cmd, env=env, cwd=tree, check=True, capture_output=True)
    soak = subprocess.run(
        cli + SOAK.split(), env=env, cwd=tree, check=True, capture_output=True, text=True
    )
    (out / "soak.json").write_text(soak.stdout)


def compare(a: Path, b: Path) -> dict:
    """Files under `a` against the same paths under `b`: {"same": [...], "differ": [...],
    "missing": [...]} (relative paths)."""
    result: dict[str, list[str]] = {"same": [], "differ": [], "missing": []}
    for f in sorted(p for p in a.rglob("*") if p.is_file() and p.suffix != ".png"):
        rel = str(f.relative_to(a))
        g = b / rel
        if not g.is_file():
            result["missing"].append(rel)
            continue
        if f.suffix == ".json":
            same = _without_timing(json.loads(f.read_text())) == _without_timing(
                json.loads(g.read_text())
            )
        else:
            same = f.read_bytes() == g.read_bytes()
        result["same" if same else "differ"].append(rel)
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trees", nargs=2, type=Path, required=True, metavar=("A", "B"))
    args = parser.parse_args(argv)
    for tree in args.trees:
        if not (tree / "odin_mj" / "__init__.py").is_file():
            parser.error(f"{tree} is not an odin-mj checkout (no odin_mj/__init__.py)")
    with tempfile.TemporaryDirectory(prefix="odin-mj-bitwise-") as tmp:
        outs = [Path(tmp) / "A", Path(tmp) / "B"]
        for tree, out in zip(args.trees, outs, strict=True):
            out.mkdir()
            run_tree(tree, out)
        result = compare(*outs)
    bad = result["differ"] + result["missing"]
    print(json.dumps({"trees": [str(t) for t in args.trees], **result, "neutral": not bad}))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
