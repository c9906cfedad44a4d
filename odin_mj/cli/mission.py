"""`odin-mj mission`: the target-following mission on the learnt weights."""

from __future__ import annotations

import argparse
import dataclasses
import json

from odin_mj.apps.mission import WEIGHTS_DIR, run_mission
from odin_mj.apps.rerun_log import import_rerun
from odin_mj.behavior.coordination import COORDINATORS
from odin_mj.cli.faults import add_mission_plant, mission_config
from odin_mj.cli.options import (
    add_mission_seconds,
    add_no_video,
    add_out,
    add_seed,
    add_sonar_diagonals,
    add_target_gate,
    add_water,
    add_weights,
    check_video_tools,
)
from odin_mj.perception.water import WATER_LEVELS
from odin_mj.tasks.mission import MissionConfig
from odin_mj.tasks.paths import SHIPPED_PATHS


def add_target_path(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--target-path",
        default=MissionConfig.target_path,
        help=f"the target's path: a shipped one ({', '.join(SHIPPED_PATHS)}) or a CSV t,x,y,z",
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--coordinator", choices=list(COORDINATORS), default="hybrid", help="the coordinator"
    )
    add_target_path(parser)
    add_weights(parser)
    add_mission_plant(parser)
    add_water(parser, WATER_LEVELS)
    add_target_gate(parser)
    add_sonar_diagonals(parser)
    add_mission_seconds(parser)
    add_seed(parser, "the mission's seed: 0 starts at the path's t = 0, others at a random point")
    add_out(parser, "runs/mission", "metrics.json, Figs. 12-15, mission.mp4")
    add_no_video(parser)
    parser.add_argument(
        "--rerun",
        metavar="FILE.rrd",
        default=None,
        help="also record the mission for the Rerun viewer (3-D paths, camera and detector, "
        "sonars, activations and commands on one timeline); needs pip install 'odin-mj[viz]' "
        "(default: none)",
    )


def perception_options(
    config: MissionConfig | None, args: argparse.Namespace
) -> MissionConfig | None:
    """`config` (None: the paper's pool) with the perception options of `args`: the water
    level (``--water``), the restoration of its colour cast (``--water-restoration``), the
    tracker's gate (``--target-gate``) and the sonar's diagonals (``--sonar-diagonals``); none
    of them leaves `config` as it is."""
    changed = args.target_gate or args.water_restoration or args.sonar_diagonals != "activation"
    if args.water == "clear" and not changed:
        return config
    config = config or MissionConfig()
    perception = dataclasses.replace(
        config.perception.in_water(args.water),
        target_gate=args.target_gate,
        water_restoration=args.water_restoration,
        sonar_diagonals=args.sonar_diagonals,
    )
    return dataclasses.replace(config, perception=perception)


def run(args: argparse.Namespace) -> int:
    config = perception_options(mission_config(args), args)
    if not args.no_video:
        check_video_tools()
    if args.rerun is not None:
        import_rerun()  # a missing extra ends the run now, in one line
    metrics = run_mission(
        args.seconds,
        args.coordinator,
        args.seed,
        args.target_path,
        args.weights or WEIGHTS_DIR,
        args.out,
        not args.no_video,
        config,
        rerun=args.rerun,
    )
    print(json.dumps({k: v for k, v in metrics.items() if k != "config"}))
    print(
        f"wrote {args.out}/metrics.json, fig12-15 PNGs"
        + ("" if args.no_video else " and mission.mp4")
        + ("" if args.rerun is None else f"; the recording {args.rerun}")
    )
    return 0
