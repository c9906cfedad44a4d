"""The mission's plant, sensor and fault options (mission, compare, benchmark; train takes the
thrust saturation), and the `MissionConfig` they make.

A fault option means the same in every command; the benchmark applies it to every run.
"""

from __future__ import annotations

import argparse

from odin_mj.cli.options import (
    BLACKOUT_S,
    MAX_CURRENT_MPS,
    bounded,
    number,
    time_point,
    vector3,
)
from odin_mj.perception.pipeline import PerceptionConfig
from odin_mj.sim.allocation import SATURATION_MODES
from odin_mj.sim.control import ControllerConfig
from odin_mj.sim.current import DEFAULT_TAU_S, CurrentConfig
from odin_mj.sim.params import BEHAVIOR_PERIOD_S
from odin_mj.tasks.mission import MissionConfig


def add_saturation(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--thrust-saturation",
        choices=list(SATURATION_MODES),
        default=ControllerConfig.thrust_saturation,
        help="how thrust allocation saturates: one scale for the whole wrench (every shipped "
        "result) or one per thruster group (horizontal / vertical), so that a saturated surge "
        "leaves heave alone",
    )


def add_faults(parser: argparse.ArgumentParser, every_run: bool = False) -> None:
    """--fail-thruster, --sonar-dropout, --lose-target, --current (`every_run`: the benchmark's,
    applied to each of its runs)."""
    where = " in every run" if every_run else ""
    parser.add_argument(
        "--fail-thruster",
        type=int,
        choices=range(1, 9),
        metavar="1..8",
        help=f"fault{where}: this thruster delivers nothing (default: none)",
    )
    parser.add_argument(
        "--sonar-dropout",
        type=float,  # checked in check_sonar_dropout (tests/test_mission.py: a return of 2)
        metavar="P",
        default=PerceptionConfig.sonar_dropout,
        help=f"fault{where}: probability that a sonar reads no return",
    )
    parser.add_argument(
        "--lose-target",
        type=time_point,
        default=None,
        metavar="T",
        help=f"fault{where}: the camera loses the target for {BLACKOUT_S:g} s from time T "
        "(default: never)",
    )
    parser.add_argument(
        "--current",
        type=vector3,
        default=None,
        metavar="VX,VY,VZ",
        help=f"a uniform water current{where}, m/s in the world frame (x across the pool, y "
        "along ODIN's heading, z up), e.g. 0.1,0,0 (default: still water)",
    )


def add_mission_plant(parser: argparse.ArgumentParser) -> None:
    """The mission's (and compare's) plant and faults: `add_faults`, the realistic sensors, a
    random current and the thrust saturation."""
    add_faults(parser)
    parser.add_argument(
        "--realistic-sensors",
        action="store_true",
        help="sensors as a pool has them (PerceptionConfig.realistic: sonar noise, lost pings, "
        "blanking, steep echoes lost off smooth faces; camera turbidity and noise) instead of "
        "the paper's ideal pool; --sonar-dropout, if given, replaces its ping loss",
    )
    parser.add_argument(
        "--current-random",
        type=bounded(number, 0.0, MAX_CURRENT_MPS),
        default=0.0,
        metavar="SIGMA",
        help="make the current vary: an Ornstein-Uhlenbeck process about --current (or still "
        "water) with this stationary standard deviation (m/s) on x and y, correlation time "
        f"{DEFAULT_TAU_S:g} s, seeded by --seed",
    )
    add_saturation(parser)


def check_sonar_dropout(probability: float) -> None:
    if not 0.0 <= probability <= 1.0:  # NaN fails this too
        raise ValueError(
            f"argument --sonar-dropout: must be a probability in [0, 1], got {probability}"
        )


def check_mission_seconds(seconds: float) -> None:
    """A mission runs at least one behavior period."""
    if seconds < BEHAVIOR_PERIOD_S:
        raise ValueError(
            f"argument --seconds: must be at least one behavior period ({BEHAVIOR_PERIOD_S:g} "
            f"s), got {seconds:g}"
        )


def target_lost(args: argparse.Namespace) -> tuple[float, float] | None:
    """``MissionConfig.target_lost`` of ``--lose-target``: (start s, duration s) or None."""
    return None if args.lose_target is None else (args.lose_target, BLACKOUT_S)


def failed_thruster(args: argparse.Namespace) -> int | None:
    """The failed thruster's index (``--fail-thruster`` counts from 1), or None."""
    return None if args.fail_thruster is None else args.fail_thruster - 1


def mission_config(args: argparse.Namespace) -> MissionConfig:
    """The MissionConfig of `odin-mj mission`'s (and compare's) options, each checked."""
    check_sonar_dropout(args.sonar_dropout)
    check_mission_seconds(args.seconds)
    if args.lose_target is not None and not args.lose_target < args.seconds:
        raise ValueError(
            f"argument --lose-target: must fall inside the run, [0, {args.seconds:g}) s, "
            f"got {args.lose_target:g}"
        )
    current = None
    if args.current is not None or args.current_random > 0:
        current = CurrentConfig(
            mean_world=args.current or (0.0, 0.0, 0.0), sigma=args.current_random
        )
    if args.realistic_sensors:
        dropout = {"sonar_dropout": args.sonar_dropout} if args.sonar_dropout > 0 else {}
        perception = PerceptionConfig.realistic(**dropout)
    else:
        perception = PerceptionConfig(sonar_dropout=args.sonar_dropout)
    return MissionConfig(
        control=ControllerConfig(thrust_saturation=args.thrust_saturation),
        perception=perception,
        failed_thruster=failed_thruster(args),
        target_lost=target_lost(args),
        current=current,
    )


def benchmark_config(args: argparse.Namespace) -> MissionConfig | None:
    """The MissionConfig of the benchmark's fault and plant options (None: the paper's pool;
    the blackout of ``--lose-target`` is passed to the benchmark apart)."""
    check_sonar_dropout(args.sonar_dropout)
    if (
        args.fail_thruster is None
        and not args.sonar_dropout
        and args.current is None
        and args.thrust_saturation == ControllerConfig.thrust_saturation
    ):
        return None
    return MissionConfig(
        control=ControllerConfig(thrust_saturation=args.thrust_saturation),
        perception=PerceptionConfig(sonar_dropout=args.sonar_dropout),
        failed_thruster=failed_thruster(args),
        current=None if args.current is None else CurrentConfig(mean_world=args.current),
    )
