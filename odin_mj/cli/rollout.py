"""`odin-mj rollout`: scripted velocity set-points through the low-level loop; MP4 and a
tracking plot."""

from __future__ import annotations

import argparse
import json

from odin_mj.apps.rollout import SCRIPT_SECONDS, run_rollout
from odin_mj.cli.options import add_no_video, add_out, capped, check_video_tools, positive_float
from odin_mj.sim import limits
from odin_mj.sim.control import CONTROLLERS, ControllerConfig


def add_arguments(parser: argparse.ArgumentParser) -> None:
    shortest = 1.0 / ControllerConfig.rate_hz  # one controller period
    parser.add_argument(
        "--seconds",
        type=capped(positive_float, shortest, limits.ROLLOUT_SECONDS),
        default=SCRIPT_SECONDS,
        help="simulated seconds; the default is the script once (it repeats), not a mission",
    )
    add_out(parser, "runs/rollout", "rollout.json, rollout.png, rollout.mp4")
    parser.add_argument(
        "--controller",
        choices=sorted(CONTROLLERS),
        default="adaptive",
        help="the low-level velocity controller",
    )
    add_no_video(parser)


def run(args: argparse.Namespace) -> int:
    if not args.no_video:
        check_video_tools()
    summary = run_rollout(args.seconds, args.out, args.controller, video=not args.no_video)
    print(json.dumps({k: v for k, v in summary.items() if k != "controller_config"}))
    print(f"wrote {args.out}/rollout.png" + ("" if args.no_video else " and rollout.mp4"))
    return 0
