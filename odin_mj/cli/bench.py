"""`odin-mj bench`: costs against bare MuJoCo, measured in one run."""

from __future__ import annotations

import argparse
import json

from odin_mj.apps.bench import run_all
from odin_mj.cli.options import add_json


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_json(parser)
    parser.add_argument("--quick", action="store_true", help="short measurements (smoke test)")


def run(args: argparse.Namespace) -> int:
    results = run_all(quick=args.quick)
    if args.json:
        print(json.dumps(results))
    else:
        for key, value in results.items():
            print(f"{key:40s} {value:.4g}" if isinstance(value, float) else f"{key:40s} {value}")
    return 0
