"""`odin-mj paths`: random target paths in the paper's envelope, as CSVs and a figure."""

from __future__ import annotations

import argparse

from odin_mj.apps.benchmark import TUNING_PATH_SEED
from odin_mj.apps.paths_cmd import random_paths
from odin_mj.cli.options import add_out, add_path_seed, add_renamed, capped, positive_int
from odin_mj.sim import limits


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--random",
        type=capped(positive_int, 1, limits.PATHS),
        required=True,
        metavar="N",
        help="how many paths",
    )
    seed = add_path_seed(
        parser,
        TUNING_PATH_SEED,
        f"the paths' generator seed ({TUNING_PATH_SEED}: the benchmark's tuning set); "
        "--seed is its old spelling",
    )
    add_renamed(parser, "--seed", seed)
    add_out(parser, None, "CSVs, paths.json, paths.png")


def run(args: argparse.Namespace) -> int:
    files = random_paths(args.random, args.path_seed, args.out)
    print(f"wrote {len(files)} paths into {args.out} (CSVs, paths.json, paths.png)")
    return 0
