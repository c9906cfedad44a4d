"""`odin-mj soak`: hours of random driving and faults, checked for NaNs, MuJoCo warnings and
memory growth."""

from __future__ import annotations

import argparse
import json

from odin_mj.apps.soak import run_soak
from odin_mj.cli.options import add_json, add_no_progress, add_seed, capped, positive_float
from odin_mj.sim import limits


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--hours",
        type=capped(positive_float, 1e-6, limits.SOAK_HOURS),
        default=1.0,
        help="simulated hours (a soak is hours long: its length in hours, not --seconds)",
    )
    add_seed(parser, "the soak's seed (its set-points, faults and sensors)")
    add_json(parser)
    add_no_progress(parser)


def run(args: argparse.Namespace) -> int:
    report = run_soak(args.hours, args.seed, progress=not args.no_progress)
    if args.json:
        print(json.dumps(report))
    else:
        for key, value in report.items():
            print(f"{key:28s} {value:.6g}" if isinstance(value, float) else f"{key:28s} {value}")
    return 0 if report["ok"] else 1
