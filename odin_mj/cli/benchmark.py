"""`odin-mj benchmark`: coordinators x paths x seeds in parallel; table, JSON, figure."""

from __future__ import annotations

import argparse
from pathlib import Path

from odin_mj.apps.benchmark import REPORTING_PATH_SEED, TUNING_PATH_SEED, run_benchmark
from odin_mj.cli.faults import (
    add_faults,
    add_saturation,
    benchmark_config,
    check_mission_seconds,
    target_lost,
)
from odin_mj.cli.mission import perception_options
from odin_mj.cli.options import (
    add_batch,
    add_mission_seconds,
    add_no_progress,
    add_out,
    add_path_seed,
    add_seeds,
    add_sonar_diagonals,
    add_target_gate,
    add_water,
    add_weights,
    add_workers,
)
from odin_mj.perception.water import WATER_LEVELS
from odin_mj.sim import limits
from odin_mj.tasks.scenes import OBSTACLES

#: Every coordinator the README's benchmark compares.
DEFAULT_COORDINATORS = "hybrid,hybrid-paper,subsumption,schema"


def path_items(text: str) -> str:
    """``--paths``: the random:N items checked here, before any path is generated (N an
    integer >= 1, the items' sum within ``limits.PATHS``); names and files are checked by the
    benchmark, which reads them."""
    total = 0
    for item in (i.strip() for i in text.split(",")):
        if not item.startswith("random:"):
            continue
        count = item.partition(":")[2]
        try:
            n = int(count)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{item!r}: expected random:N with N an integer"
            ) from None
        if n < 1:
            raise argparse.ArgumentTypeError(f"{item!r}: N must be >= 1")
        total += n
    if total > limits.PATHS.value:
        raise argparse.ArgumentTypeError(
            f"{text} asks for {total} random paths, above {limits.PATHS.describe()}"
        )
    return text


def obstacle_scenes(text: str) -> tuple[int, int]:
    """``--obstacles SEED:COUNT``: a scene seed (an integer >= 0) and the obstacles per scene
    (0 to ``odin_mj.tasks.scenes.OBSTACLES``)."""
    seed, sep, count = text.partition(":")
    try:
        values = int(seed), int(count)
    except ValueError:
        values = None
    if not sep or values is None:
        raise argparse.ArgumentTypeError(f"{text!r}: expected SEED:COUNT, two integers")
    if values[0] < 0 or not 0 <= values[1] <= OBSTACLES.value:
        raise argparse.ArgumentTypeError(
            f"{text!r}: SEED must be >= 0 and COUNT in 0..{OBSTACLES.value:g} "
            f"({OBSTACLES.describe()})"
        )
    return values


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--paths",
        type=path_items,
        default="random:6",
        help="comma-separated: random:N, shipped path names, CSV files",
    )
    add_path_seed(
        parser,
        TUNING_PATH_SEED,
        f"seed of the random paths ({TUNING_PATH_SEED}: the tuning set; "
        f"{REPORTING_PATH_SEED}: the reporting set)",
    )
    add_seeds(parser)
    parser.add_argument(
        "--coordinators",
        default=DEFAULT_COORDINATORS,
        help="comma-separated coordinators, each NAME[:switch...], e.g. hybrid:per_axis=0, "
        "hybrid:+reacquire-target, hybrid:command=velocity",
    )
    parser.add_argument(
        "--add-behavior",
        action="append",
        default=[],
        metavar="NAME",
        help="add a behavior below the mission's two for every coordinator "
        "(repeatable), e.g. reacquire-target",
    )
    add_mission_seconds(parser)
    add_workers(parser)
    add_batch(parser, "missions")
    add_weights(parser)
    add_faults(parser, every_run=True)
    add_saturation(parser)
    add_water(parser, WATER_LEVELS)
    add_target_gate(parser)
    add_sonar_diagonals(parser)
    parser.add_argument(
        "--obstacles",
        type=obstacle_scenes,
        default=None,
        metavar="SEED:COUNT",
        help="put path i on obstacle scene i of SEED: COUNT pillars and boxes placed clear of "
        "it (docs/obstacles.md); the scenes go to OUT/scenes (default: none, the empty pool)",
    )
    add_out(parser, "runs/benchmark", "benchmark.md, benchmark.json, benchmark.png, paths/")
    add_no_progress(parser)


def run(args: argparse.Namespace) -> int:
    check_mission_seconds(args.seconds)  # checked again by run_benchmark
    extra = "".join(f":+{name}" for name in args.add_behavior)
    result = run_benchmark(
        [p for p in args.paths.split(",") if p.strip()],
        [c.strip() + extra for c in args.coordinators.split(",") if c.strip()],
        seeds=args.seeds,
        seconds=args.seconds,
        workers=args.workers,
        out=args.out,
        path_seed=args.path_seed,
        weights=args.weights,
        progress=not args.no_progress,
        target_lost=target_lost(args),
        config=perception_options(benchmark_config(args), args),
        batch=args.batch,
        obstacles=args.obstacles,
    )
    print((Path(args.out) / "benchmark.md").read_text(), end="")
    print(
        f"wrote {args.out}/benchmark.md, benchmark.json and benchmark.png: "
        f"{result['missions']} missions, wall time {result['wall_time_s']:.0f} s"
    )
    return 0
