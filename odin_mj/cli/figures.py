"""`odin-mj figures`: the paper's learning figures (Figs. 9-11) from a training run."""

from __future__ import annotations

import argparse
import json

from odin_mj.apps.figures import learning_figures
from odin_mj.cli.options import add_out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--run", required=True, help="a training output folder (convergence.json)")
    add_out(parser, None, "the figures' PNGs and JSON")


def run(args: argparse.Namespace) -> int:
    result = learning_figures(args.run, args.out)
    print(json.dumps(result["convergence"]["trials_ge_900_per_episode"]))
    print(f"wrote figures into {args.out}")
    return 0
