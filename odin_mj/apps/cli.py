"""The `odin-mj` command line: rollout, bench (and the mission, training, sweeps, figures, soak).

Every input is checked before any long work: a bad one ends the command with exit status 2 and
one stderr line, `odin-mj <command>: error: <what is wrong>` (argparse's usage text is left
out; `--help` prints it). Ctrl-C or SIGTERM ends a command with one line too, status 130 or
143, and no output that claims a finished run (outputs are written atomically, last of all).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import signal
import sys
import threading

# The choices come from the registries (numpy only: cheap at start-up).
from odin_mj.apps.backends import BACKENDS
from odin_mj.apps.train import DOFS, LEARNERS, TRAINABLE, TrainConfig
from odin_mj.behavior.coordination import COORDINATORS
from odin_mj.learning.presets import DEFAULT_LEARNERS
from odin_mj.perception.pipeline import VELOCITY_INPUTS
from odin_mj.sim.control import CONTROLLERS
from odin_mj.tasks.paths import SHIPPED_PATHS

#: `odin-mj rollout` is a short demo (its log is kept at 20 Hz): at most an hour; `odin-mj soak`
#: is the long run.
ROLLOUT_MAX_SECONDS = 3600.0
#: Its shortest run: one 20 Hz controller period.
ROLLOUT_MIN_SECONDS = 0.05
#: Sanity limits on training's sizes (a list of this many trials is made before any work).
MAX_TRIALS = 10_000
MAX_WORKERS = 256
#: Most random paths `odin-mj paths` writes in one go.
MAX_PATHS = 10_000


class _Parser(argparse.ArgumentParser):
    """argparse with errors on one line: `odin-mj <command>: error: <message>`, status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {_one_line(message)}\n")


def _one_line(text: object) -> str:
    return " ".join(str(text).split()) or "unknown error"


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None


def _positive_float(text: str) -> float:
    value = _number(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return value


def _time_point(text: str) -> float:
    value = _number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a time >= 0 s, got {text!r}")
    return value


def _positive_int(text: str) -> int:
    value = _integer(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def _nonnegative_int(text: str) -> int:
    value = _integer(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}")
    return value


def _bounded(kind, low: float, high: float):  # noqa: ANN001, ANN202
    """`kind` (a type above) further limited to [low, high]."""

    def parse(text: str):  # noqa: ANN202
        value = kind(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be in [{low:g}, {high:g}], got {text!r}")
        return value

    parse.__name__ = kind.__name__
    return parse


#: Largest current accepted (m/s per axis): three times ODIN's top speed.
MAX_CURRENT_MPS = 1.0


def _vector3(text: str) -> tuple[float, float, float]:
    """VX,VY,VZ: a current (m/s, world frame), each a finite number within MAX_CURRENT_MPS."""
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected three numbers VX,VY,VZ in m/s, got {text!r}")
    values = tuple(_bounded(_number, -MAX_CURRENT_MPS, MAX_CURRENT_MPS)(v) for v in parts)
    return values  # type: ignore[return-value]


def _key_json_value(text: str) -> tuple[str, object]:
    key, sep, value = text.partition("=")
    if not sep or not key.isidentifier():
        raise argparse.ArgumentTypeError(f"expected FIELD=JSON, got {text!r}")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        raise argparse.ArgumentTypeError(f"value of {key} is not JSON: {value!r}") from None


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="odin-mj", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    parser.commands = sub.choices  # name -> sub-parser, for errors in the command's name

    p = sub.add_parser("rollout", help="scripted velocity set-points: MP4 and tracking plot")
    p.add_argument(
        "--seconds",
        type=_bounded(_positive_float, ROLLOUT_MIN_SECONDS, ROLLOUT_MAX_SECONDS),
        default=40.0,
    )
    p.add_argument("--out", default="runs/rollout", help="output folder")
    p.add_argument("--controller", choices=sorted(CONTROLLERS), default="adaptive")
    p.add_argument("--no-video", action="store_true")

    p = sub.add_parser("train", help="train a behavior in the simulator (trials in parallel)")
    _train_args(p)
    p.add_argument(
        "--out", default=None, help="output folder (default runs/train/<behavior>-<dof>)"
    )

    p = sub.add_parser(
        "sweep", help="a grid of training runs (the product of listed values), one table"
    )
    _train_args(p, sweep=True)
    for group, kind in (("tracker", "TrackerConfig"), ("control", "ControllerConfig")):
        p.add_argument(
            f"--{group}-set",
            action="append",
            default=[],
            type=_key_json_value,
            metavar="FIELD=JSON",
            help=f"a grid axis (JSON list) or a fixed value of a {kind} field (repeatable)",
        )
    p.add_argument(
        "--out", required=True, help="output folder: one run per cell, sweep.md, sweep.json"
    )

    p = sub.add_parser("mission", help="the target-following mission on the learnt weights")
    _mission_args(p)
    p.add_argument("--seconds", type=_positive_float, default=600.0)
    p.add_argument("--seed", type=_nonnegative_int, default=0)
    p.add_argument("--out", default="runs/mission")
    p.add_argument("--no-video", action="store_true")

    p = sub.add_parser("compare", help="every coordinator on the same paths and seeds")
    _mission_args(p, coordinator=False)
    p.add_argument("--seconds", type=_positive_float, default=600.0)
    p.add_argument("--seeds", type=_positive_int, default=3)
    p.add_argument("--out", default="runs/compare")

    p = sub.add_parser("figures", help="the paper's learning figures from a training run")
    p.add_argument("--run", required=True, help="a training output folder (convergence.json)")
    p.add_argument("--out", required=True)

    p = sub.add_parser("bench", help="costs against bare MuJoCo, measured in one run")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quick", action="store_true", help="short measurements (smoke test)")

    p = sub.add_parser(
        "soak", help="hours of random driving and faults: NaNs, MuJoCo warnings, memory"
    )
    p.add_argument(
        "--hours", type=_bounded(_positive_float, 1e-6, 10_000.0), default=1.0, help="simulated"
    )
    p.add_argument("--seed", type=_nonnegative_int, default=0)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")

    p = sub.add_parser("paths", help="random target paths in the paper's envelope: CSVs, figure")
    p.add_argument(
        "--random",
        type=_bounded(_positive_int, 1, MAX_PATHS),
        required=True,
        metavar="N",
        help="how many paths",
    )
    p.add_argument("--seed", type=_nonnegative_int, default=1, help="path seed (1: tuning set)")
    p.add_argument("--out", required=True, help="output folder: CSVs, paths.json, paths.png")

    p = sub.add_parser(
        "benchmark", help="coordinators x paths x seeds in parallel: table, JSON, figure"
    )
    p.add_argument(
        "--paths",
        default="random:6",
        help="comma-separated: random:N, shipped path names, CSV files (default random:6)",
    )
    p.add_argument(
        "--path-seed",
        type=_nonnegative_int,
        default=1,
        help="seed of the random paths (1: tuning set; 2026: reporting set)",
    )
    p.add_argument("--seeds", type=_bounded(_positive_int, 1, MAX_TRIALS), default=1)
    p.add_argument(
        "--coordinators",
        default="hybrid,hybrid-paper,subsumption,schema",
        help="comma-separated coordinators, each NAME[:switch...], e.g. hybrid:per_axis=0, "
        "hybrid:+reacquire-target, hybrid:command=velocity",
    )
    p.add_argument(
        "--add-behavior",
        action="append",
        default=[],
        metavar="NAME",
        help="add a behavior below the mission's two for every coordinator "
        "(repeatable), e.g. reacquire-target",
    )
    p.add_argument("--seconds", type=_positive_float, default=400.0)
    p.add_argument("--workers", type=_bounded(_positive_int, 1, MAX_WORKERS), default=2)
    p.add_argument("--weights", default=None, help="folder of learnt weights (default: shipped)")
    p.add_argument(
        "--lose-target",
        type=_time_point,
        default=None,
        metavar="T",
        help="fault: the camera loses the target for 20 s from time T in every run",
    )
    p.add_argument(
        "--fail-thruster",
        type=int,
        choices=range(1, 9),
        metavar="1..8",
        help="fault in every run: this thruster delivers nothing",
    )
    p.add_argument(
        "--sonar-dropout",
        type=float,
        default=0.0,
        help="fault in every run: probability that a sonar reads no return",
    )
    p.add_argument(
        "--current",
        type=_vector3,
        default=None,
        metavar="VX,VY,VZ",
        help="a uniform water current in every run, m/s, world frame",
    )
    _saturation_arg(p)
    p.add_argument("--out", default="runs/benchmark")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def _saturation_arg(p: argparse.ArgumentParser) -> None:
    from odin_mj.sim.allocation import SATURATION_MODES

    p.add_argument(
        "--thrust-saturation",
        choices=list(SATURATION_MODES),
        default="wrench",
        help="how thrust allocation saturates: one scale for the whole wrench (default, every "
        "shipped result) or one per thruster group (horizontal / vertical), so that a saturated "
        "surge leaves heave alone",
    )


def _benchmark_config(args: argparse.Namespace):  # noqa: ANN202
    """The MissionConfig of the benchmark's fault and plant options (None: the paper's pool)."""
    from odin_mj.perception.pipeline import PerceptionConfig
    from odin_mj.sim.control import ControllerConfig
    from odin_mj.sim.current import CurrentConfig
    from odin_mj.tasks.mission import MissionConfig

    if not 0.0 <= args.sonar_dropout <= 1.0:  # NaN fails this too
        raise ValueError(
            f"argument --sonar-dropout: must be a probability in [0, 1], got {args.sonar_dropout}"
        )
    if (
        args.fail_thruster is None
        and not args.sonar_dropout
        and args.current is None
        and args.thrust_saturation == "wrench"
    ):
        return None
    return MissionConfig(
        control=ControllerConfig(thrust_saturation=args.thrust_saturation),
        perception=PerceptionConfig(sonar_dropout=args.sonar_dropout),
        failed_thruster=None if args.fail_thruster is None else args.fail_thruster - 1,
        current=None if args.current is None else CurrentConfig(mean_world=args.current),
    )


def _train_args(p: argparse.ArgumentParser, sweep: bool = False) -> None:
    """The options `train` and `sweep` share (a sweep's cells are train runs)."""
    p.add_argument(
        "behavior",
        choices=TRAINABLE,
        help="a behavior alone, or 'mission': every behavior and DOF at once (--dof all)",
    )
    p.add_argument(
        "--dof", choices=list(DOFS), default=None, help="default x ('all' for train mission)"
    )
    p.add_argument(
        "--coordinator",
        choices=list(COORDINATORS),
        default=TrainConfig.coordinator,
        help="train mission: the coordinator in the loop",
    )
    p.add_argument(
        "--mission-path",
        default=TrainConfig.mission_path,
        help="train mission: the target's path (a shipped name or a CSV t,x,y,z); 'random' "
        "for a new generated path every episode (seed in --path-seed); or a comma-separated "
        "list of these cycled episode by episode, whose items may also be train-x, train-y, "
        "train-z (a DOF's own training path)",
    )
    p.add_argument(
        "--path-seed",
        type=_nonnegative_int,
        default=None,
        help="train mission: the path generator's seed of --mission-path's 'random' items "
        "(not 1 or 2026: the benchmark's tuning and reporting sets)",
    )
    p.add_argument("--trials", type=_bounded(_positive_int, 1, MAX_TRIALS), default=13)
    p.add_argument("--episodes", type=_positive_int, default=10)
    p.add_argument("--iterations", type=_positive_int, default=1000)
    p.add_argument("--seed", type=_nonnegative_int, default=0)
    p.add_argument("--workers", type=_bounded(_positive_int, 1, MAX_WORKERS), default=2)
    p.add_argument(
        "--learner",
        choices=LEARNERS,
        default=None,
        help="learner preset; default: the behavior's ("
        + ", ".join(f"{b} {name}" for b, name in DEFAULT_LEARNERS.items())
        + ")",
    )
    _saturation_arg(p)
    p.add_argument(
        "--velocity-input",
        choices=list(VELOCITY_INPUTS),
        default="water",
        help="Table II's target-speed input: through the water (default) or relative to ODIN",
    )
    p.add_argument(
        "--own-velocity-input",
        action=argparse.BooleanOptionalAction,
        default=TrainConfig.own_velocity_input,
        help="target following: add ODIN's own body velocity as a third input per DOF "
        "(not in Table II; default: on; --no-own-velocity-input gives Table II's inputs)",
    )
    p.add_argument(
        "--saturated-reset",
        action=argparse.BooleanOptionalAction,
        default=TrainConfig.saturated_reset,
        help="target following: a target error saturated at 3 m for 10 periods re-places "
        "ODIN, as a lost target does (default: on)",
    )
    p.add_argument(
        "--learner-set",
        action="append",
        default=[],
        type=_key_json_value,
        metavar="FIELD=JSON",
        help=(
            "a grid axis: a JSON list of NQLConfig values, e.g. action_gap=[0.5,0.9] or "
            "hidden=[[4,2],[32,32]]; a non-list value is fixed across the grid (repeatable)"
        )
        if sweep
        else "replace one NQLConfig field of the preset, e.g. replay_priority=0 or "
        "hidden=[64,64] (repeatable)",
    )
    p.add_argument(
        "--ground-truth",
        action="store_true",
        help="target position from the simulator instead of the camera",
    )
    p.add_argument(
        "--replace-every",
        type=_nonnegative_int,
        default=0,
        metavar="N",
        help="exploration schedule: re-place the vehicle with a random target error every N "
        "iterations (0: off, as the paper)",
    )
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="local",
        help="where the trials run: a local process pool (default) or Ray tasks "
        "(pip install 'odin-mj[ray]')",
    )
    p.add_argument(
        "--address",
        default=None,
        help="--backend ray: an existing Ray cluster (default: RAY_ADDRESS, else a private "
        "local Ray of --workers CPUs); its nodes need odin-mj and the output folder",
    )


def _mission_args(p: argparse.ArgumentParser, coordinator: bool = True) -> None:
    if coordinator:
        p.add_argument("--coordinator", choices=list(COORDINATORS), default="hybrid")
    p.add_argument(
        "--target-path",
        default="default",
        help=f"a shipped path ({', '.join(SHIPPED_PATHS)}) or a CSV t,x,y,z",
    )
    p.add_argument("--weights", default=None, help="folder of learnt weights (default: shipped)")
    p.add_argument(
        "--fail-thruster",
        type=int,
        choices=range(1, 9),
        metavar="1..8",
        help="fault: this thruster delivers nothing",
    )
    p.add_argument(
        "--sonar-dropout",
        type=float,  # checked in _mission_config (tests/test_mission.py: a return of 2)
        default=0.0,
        help="fault: probability that a sonar reads no return",
    )
    p.add_argument(
        "--lose-target",
        type=_time_point,
        default=None,
        metavar="T",
        help="fault: the camera loses the target for 20 s from time T",
    )
    p.add_argument(
        "--realistic-sensors",
        action="store_true",
        help="sensors as a pool has them (PerceptionConfig.realistic: sonar noise, lost pings, "
        "blanking, steep echoes lost off smooth faces; camera turbidity and noise) instead of "
        "the paper's ideal pool; --sonar-dropout, if given, replaces its ping loss",
    )
    p.add_argument(
        "--current",
        type=_vector3,
        default=None,
        metavar="VX,VY,VZ",
        help="a uniform water current, m/s in the world frame (x across the pool, y along "
        "ODIN's heading, z up), e.g. 0.1,0,0",
    )
    p.add_argument(
        "--current-random",
        type=_bounded(_number, 0.0, MAX_CURRENT_MPS),
        default=0.0,
        metavar="SIGMA",
        help="make the current vary: an Ornstein-Uhlenbeck process about --current (or still "
        "water) with this stationary standard deviation (m/s) on x and y, correlation time "
        "60 s, seeded by --seed",
    )
    _saturation_arg(p)


def _mission_config(args: argparse.Namespace):
    from odin_mj.perception.pipeline import PerceptionConfig
    from odin_mj.tasks.mission import MissionConfig

    if not 0.0 <= args.sonar_dropout <= 1.0:  # NaN fails this too
        raise ValueError(
            f"argument --sonar-dropout: must be a probability in [0, 1], got {args.sonar_dropout}"
        )
    period = MissionConfig().period_s
    if args.seconds < period:
        raise ValueError(
            f"argument --seconds: must be at least one behavior period ({period:g} s), "
            f"got {args.seconds:g}"
        )
    if args.lose_target is not None and not args.lose_target < args.seconds:
        raise ValueError(
            f"argument --lose-target: must fall inside the run, [0, {args.seconds:g}) s, "
            f"got {args.lose_target:g}"
        )
    from odin_mj.sim.current import CurrentConfig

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
    from odin_mj.sim.control import ControllerConfig

    return MissionConfig(
        control=ControllerConfig(thrust_saturation=args.thrust_saturation),
        perception=perception,
        failed_thruster=None if args.fail_thruster is None else args.fail_thruster - 1,
        target_lost=None if args.lose_target is None else (args.lose_target, 20.0),
        current=current,
    )


class Interrupted(KeyboardInterrupt):
    """SIGTERM, raised where the command is, so that its clean-up runs as on Ctrl-C."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextlib.contextmanager
def _sigterm_as_interrupt(received: list[int]):
    """SIGTERM (and Ctrl-C's SIGINT, unless it is ignored) raises `Interrupted` where the
    command is; its number is also appended to `received`, because a handler that raises
    inside a C call made through ctypes (PyOpenGL's rendering) reaches Python as
    `ctypes.ArgumentError("argument 1: Interrupted: SIGTERM")`, not as the exception it
    raised (Python's own SIGINT handler arrives the same way, and left nothing to recognise)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):  # noqa: ANN001, ARG001
        received.append(signum)
        raise Interrupted(signum)

    previous = {signal.SIGTERM: signal.signal(signal.SIGTERM, handler)}
    # A SIGINT that is ignored (a background job of a shell without job control) stays so.
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous[signal.SIGINT] = signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:  # reported by the command's parser, so that the line names the command
        parser.commands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    where = f"{parser.prog} {args.command}"
    received: list[int] = []
    try:
        with _sigterm_as_interrupt(received):
            return _run(args)
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: outputs are left unfinished
        return _interrupted(where, getattr(exc, "signum", signal.SIGINT))
    except Exception as exc:
        if received:  # SIGTERM or SIGINT, seen through whatever a C call turned it into
            return _interrupted(where, received[0])
        if isinstance(exc, (ValueError, OSError)):  # bad input (WeightsError is a ValueError)
            print(f"{where}: error: {_one_line(exc)}", file=sys.stderr)
            return 2
        raise


def _interrupted(where: str, signum: int) -> int:
    name = signal.Signals(signum).name
    print(f"\n{where}: interrupted ({name}); no finished outputs written", file=sys.stderr)
    return 128 + int(signum)


def _check_video_tools() -> None:
    """The encoder exists (an MP4 is written at the end of a run: check it at the start)."""
    try:
        import imageio_ffmpeg
        import mediapy  # noqa: F401

        imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError) as exc:
        raise OSError(f"no video encoder ({exc}); pass --no-video") from None


def _train_config(args: argparse.Namespace, learner_overrides: dict):  # noqa: ANN202
    """The TrainConfig of `train`'s options (a sweep's base, before its grid)."""
    from odin_mj.apps.train import TrainConfig

    return TrainConfig(
        behavior=args.behavior,
        dof=args.dof or ("all" if args.behavior == "mission" else "x"),
        coordinator=args.coordinator,
        mission_path=args.mission_path,
        path_seed=args.path_seed,
        trials=args.trials,
        episodes=args.episodes,
        iterations=args.iterations,
        seed=args.seed,
        learner=args.learner,
        ground_truth=args.ground_truth,
        replace_every=args.replace_every,
        velocity_input=args.velocity_input,
        learner_overrides=learner_overrides,
        # Only a non-default plant goes into the run's config, which stays as it was otherwise.
        control_overrides=(
            {}
            if args.thrust_saturation == "wrench"
            else {"thrust_saturation": args.thrust_saturation}
        ),
        # The two switches: TrainConfig's defaults unless given.
        **{
            k: v
            for k, v in (
                ("own_velocity_input", args.own_velocity_input),
                ("saturated_reset", args.saturated_reset),
            )
            if v is not None
        },
    )


def _run(args: argparse.Namespace) -> int:
    from odin_mj.apps.outputs import prepare_output_dir

    if args.command == "rollout":
        from odin_mj.apps.rollout import run_rollout

        if not args.no_video:
            _check_video_tools()
        summary = run_rollout(args.seconds, args.out, args.controller, video=not args.no_video)
        print(json.dumps({k: v for k, v in summary.items() if k != "controller_config"}))
        print(f"wrote {args.out}/rollout.png" + ("" if args.no_video else " and rollout.mp4"))
        return 0
    if args.command == "train":
        from odin_mj.apps.backends import make_backend
        from odin_mj.apps.train import train

        cfg = _train_config(args, dict(args.learner_set))
        backend = make_backend(args.backend, args.address)  # a missing Ray ends it here
        out = args.out or f"runs/train/{cfg.behavior}-{cfg.dof}"
        prepare_output_dir(out)  # before the trials: a folder that cannot be written ends it now
        with backend:
            result = train(cfg, out, args.workers, backend)
        finals = [t["episode_rewards"][-1] for t in result["trials"]]
        print(
            f"wrote {out}/convergence.json: {len(finals)} trials, last-episode reward "
            f"mean {sum(finals) / len(finals):.1f}, wall time {result['wall_time_s']:.0f} s"
        )
        return 0
    if args.command == "sweep":
        from odin_mj.apps.backends import make_backend
        from odin_mj.apps.sweep import plan_sweep, run_sweep, table

        # Every cell is checked, and the backend made, before any folder or run.
        plan = plan_sweep(
            _train_config(args, {}), args.learner_set, args.tracker_set, args.control_set
        )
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
    if args.command in ("mission", "compare"):
        from odin_mj.apps.mission import WEIGHTS_DIR, run_mission

        weights = args.weights or WEIGHTS_DIR
        config = _mission_config(args)
        if args.command == "mission" and not args.no_video:
            _check_video_tools()
        if args.command == "mission":
            metrics = run_mission(
                args.seconds,
                args.coordinator,
                args.seed,
                args.target_path,
                weights,
                args.out,
                not args.no_video,
                config,
            )
            print(json.dumps({k: v for k, v in metrics.items() if k != "config"}))
            print(
                f"wrote {args.out}/metrics.json, fig12-15 PNGs"
                + ("" if args.no_video else " and mission.mp4")
            )
            return 0
        from odin_mj.apps.compare import compare

        table = compare(args.seconds, args.seeds, args.target_path, weights, args.out, config)
        print(table)
        return 0
    if args.command == "figures":
        from odin_mj.apps.figures import learning_figures

        result = learning_figures(args.run, args.out)
        print(json.dumps(result["convergence"]["trials_ge_900_per_episode"]))
        print(f"wrote figures into {args.out}")
        return 0
    if args.command == "soak":
        from odin_mj.apps.soak import run_soak

        report = run_soak(args.hours, args.seed, progress=not args.no_progress)
        if args.json:
            print(json.dumps(report))
        else:
            for key, value in report.items():
                print(
                    f"{key:28s} {value:.6g}" if isinstance(value, float) else f"{key:28s} {value}"
                )
        return 0 if report["ok"] else 1
    if args.command == "paths":
        from odin_mj.apps.paths_cmd import random_paths

        files = random_paths(args.random, args.seed, args.out)
        print(f"wrote {len(files)} paths into {args.out} (CSVs, paths.json, paths.png)")
        return 0
    if args.command == "benchmark":
        from pathlib import Path

        from odin_mj.apps.benchmark import run_benchmark

        period = 1.0  # MissionConfig().period_s, checked again by run_benchmark
        if args.seconds < period:
            raise ValueError(
                f"argument --seconds: must be at least one behavior period ({period:g} s), "
                f"got {args.seconds:g}"
            )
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
            target_lost=None if args.lose_target is None else (args.lose_target, 20.0),
            config=_benchmark_config(args),
        )
        print((Path(args.out) / "benchmark.md").read_text(), end="")
        print(
            f"wrote {args.out}/benchmark.md, benchmark.json and benchmark.png: "
            f"{result['missions']} missions, wall time {result['wall_time_s']:.0f} s"
        )
        return 0
    if args.command == "bench":
        from odin_mj.apps.bench import run_all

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
