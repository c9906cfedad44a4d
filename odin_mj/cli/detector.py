"""`odin-mj detector`: the camera detector's recall, false positives and range error against
range at each water level (docs/water.md)."""

from __future__ import annotations

import argparse

from odin_mj.apps.detector_range import RangeRecipe, run_detector_range
from odin_mj.cli.options import add_no_progress, add_out, capped, nonnegative_int, positive_int
from odin_mj.perception.water import WATER_LEVELS
from odin_mj.sim import limits


def level_names(text: str) -> tuple[str, ...]:
    """``--levels``: comma-separated names of ``WATER_LEVELS``, each once."""
    levels = tuple(item.strip() for item in text.split(",") if item.strip())
    unknown = [name for name in levels if name not in WATER_LEVELS]
    if not levels or unknown or len(set(levels)) != len(levels):
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected distinct names among {', '.join(WATER_LEVELS)}"
        )
    return levels


def add_arguments(parser: argparse.ArgumentParser) -> None:
    recipe = RangeRecipe()
    parser.add_argument(
        "--levels",
        type=level_names,
        default=",".join(recipe.levels),
        help="comma-separated water levels, lightest first",
    )
    parser.add_argument(
        "--samples",
        type=capped(positive_int, 1, limits.SEEDS),
        default=recipe.samples,
        help="frames per range and level: one on the camera's axis, the rest off it",
    )
    parser.add_argument(
        "--absent",
        type=capped(nonnegative_int, 0, limits.SEEDS),
        default=recipe.absent,
        help="frames per level with the target hidden (false positives with nothing in view)",
    )
    parser.add_argument(
        "--placement-seed",
        type=nonnegative_int,
        default=recipe.seed,
        help="seed of the target's placements (the same at every level)",
    )
    parser.add_argument(
        "--water-restoration",
        action="store_true",
        help="undo the water's colour cast before the segmentation (docs/water.md, "
        "Restoration); off: the frame as it is (default: off)",
    )
    add_out(parser, "runs/detector", "detector_range.json, detector_range.png")
    add_no_progress(parser)


def run(args: argparse.Namespace) -> int:
    levels = args.levels if isinstance(args.levels, tuple) else level_names(args.levels)
    recipe = RangeRecipe(
        samples=args.samples,
        absent=args.absent,
        seed=args.placement_seed,
        levels=levels,
        restoration=args.water_restoration,
    )
    result = run_detector_range(args.out, recipe, progress=not args.no_progress)
    for level, curve in result["levels"].items():
        print(
            f"{level}: recall >= 0.95 to {curve['recall_at_least_095_to_m']:g} m, below 0.5 "
            f"from {curve['recall_below_half_from_m']} m, false positives with the target "
            f"hidden {curve['absent_false_positive_rate']}"
        )
    print(
        f"wrote {args.out}/detector_range.json and detector_range.png "
        f"({result['wall_time_s']:.0f} s)"
    )
    return 0
