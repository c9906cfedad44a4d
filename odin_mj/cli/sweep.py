"""`odin-mj sweep`: a grid of training runs (the product of the listed values), one table."""

from __future__ import annotations

import argparse

from odin_mj.apps.backends import make_backend
from odin_mj.apps.outputs import prepare_output_dir
from odin_mj.apps.sweep import plan_sweep, run_sweep, table
from odin_mj.cli.options import add_out, key_json_value
from odin_mj.cli.train import add_train_options, train_config


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_train_options(parser, sweep=True)
    for group, kind in (("tracker", "TrackerConfig"), ("control", "ControllerConfig")):
        parser.add_argument(
            f"--{group}-set",
            action="append",
            default=[],
            type=key_json_value,
            metavar="FIELD=JSON",
            help=f"a grid axis (JSON list) or a fixed value of a {kind} field (repeatable)",
        )
    add_out(parser, None, "one run per cell, sweep.md, sweep.json")


def run(args: argparse.Namespace) -> int:
    # Every cell is checked, and the backend made, before any folder or run.
    plan = plan_sweep(train_config(args, {}), args.learner_set, args.tracker_set, args.control_set)
    backend = make_backend(args.backend, args.address)
    prepare_output_dir(args.out)
    with backend:
        payload = run_sweep(plan, args.out, args.workers, backend)
    print(table(payload), end="")
    print(
        f"wrote {args.out}/sweep.md and sweep.json: {len(plan.cells)} cells, "
        f"wall time {payload['wall_time_s']:.0f} s"
    )
    return 0
