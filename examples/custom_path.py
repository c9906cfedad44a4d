"""Run the mission on a target path of your own.

A path is a CSV file with the header ``t,x,y,z`` and one waypoint a line: time (s) and position
(m) in the world frame (z up, the water surface at z = 0, the pool's interior x in [-8, 8],
y in [-10, 10], z in [-8, 0]). The path is closed: the last waypoint repeats the first position,
and its time is the period. Two waypoints at one place are a dwell. The loader checks the bounds
and the target's speed on the interpolated curve and names the line of any bad value.

This script writes a small loop at mid depth and runs ``odin-mj mission --target-path FILE``
on it.

    python examples/custom_path.py [--out runs/custom-path] [--seconds 300] [--short]
"""

import argparse
import json
from pathlib import Path

from odin_mj.cli import main as odin_mj

#: A square loop near the default path's start (0, 2, -4): 30 s a side, about 0.07 m/s, with a
#: 5 s dwell at one corner.
WAYPOINTS = [
    (0.0, 0.0, 2.0, -4.0),
    (30.0, 2.0, 2.0, -4.0),
    (60.0, 2.0, 4.0, -3.0),
    (65.0, 2.0, 4.0, -3.0),
    (95.0, -2.0, 4.0, -3.0),
    (125.0, -2.0, 2.0, -4.0),
    (155.0, 0.0, 2.0, -4.0),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/custom-path"), help="output folder")
    parser.add_argument("--seconds", type=float, default=300.0, help="mission length (s)")
    parser.add_argument("--short", action="store_true", help="a 5 s mission (a smoke test)")
    args = parser.parse_args()
    seconds = 5.0 if args.short else args.seconds

    args.out.mkdir(parents=True, exist_ok=True)
    csv = args.out / "square.csv"
    csv.write_text("t,x,y,z\n" + "".join(f"{t},{x},{y},{z}\n" for t, x, y, z in WAYPOINTS))
    status = odin_mj(
        ["mission", "--target-path", str(csv), "--seconds", str(seconds), "--no-video",
         "--out", str(args.out / "mission")]
    )  # fmt: skip
    if status:
        raise SystemExit(status)
    metrics = json.loads((args.out / "mission" / "metrics.json").read_text())
    print(
        f"{csv}: in view {metrics['target_visible_fraction']:.0%}, "
        f"collisions {metrics['collisions']}, RMSE x / y / z "
        + " / ".join(f"{metrics['tracking_rmse_m'][k]:.2f}" for k in "xyz")
        + " m"
    )


if __name__ == "__main__":
    main()
