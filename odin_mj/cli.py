"""The `odin-mj` command line: rollout, bench (and the mission, training, figures)."""

from __future__ import annotations

import argparse
import json
import sys


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="odin-mj", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("rollout", help="scripted velocity set-points: MP4 and tracking plot")
    p.add_argument("--seconds", type=_positive_float, default=40.0)
    p.add_argument("--out", default="runs/rollout", help="output folder")
    p.add_argument("--controller", choices=["adaptive", "pid"], default="adaptive")
    p.add_argument("--no-video", action="store_true")

    p = sub.add_parser("bench", help="costs against bare MuJoCo, measured in one run")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quick", action="store_true", help="short measurements (smoke test)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "rollout":
        from odin_mj.rollout import run_rollout

        summary = run_rollout(args.seconds, args.out, args.controller, video=not args.no_video)
        print(json.dumps({k: v for k, v in summary.items() if k != "controller_config"}))
        print(f"wrote {args.out}/rollout.png" + ("" if args.no_video else " and rollout.mp4"))
        return 0
    if args.command == "bench":
        from odin_mj.bench import run_all

        results = run_all(quick=args.quick)
        if args.json:
            print(json.dumps(results))
        else:
            for key, value in results.items():
                print(
                    f"{key:40s} {value:.4g}" if isinstance(value, float) else f"{key:40s} {value}"
                )
        return 0
    return 2


if __name__ == "__main__":
    sys.exit(main())
