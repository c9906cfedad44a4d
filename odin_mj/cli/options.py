"""What every command's options share: the parser, the argument types, the limits, and the
options several commands take, each with one name, one meaning and one default.

Only the standard library and ``odin_mj.sim.limits`` (the caps, itself only the standard
library) are imported here, so that `odin-mj --help` loads nothing else.

Every size an option gives has the cap of ``odin_mj.sim.limits`` (``capped``): a value above it
ends the command before any work, naming the option, the value, the cap and its reason.

The shared options:

- ``--seed S``: the seed of a run (mission, soak) or a training run's base seed (trial k uses the
  seed sequence (S, k)); 0 by default everywhere.
- ``--seeds K``: how many seeds a comparison runs, seeds 0..K-1 (compare, benchmark); 1 by
  default. A count, not a seed: ``--seed`` and ``--seeds`` are two options.
- ``--path-seed S``: the seed of the random target paths (paths, benchmark; train mission's
  ``random`` items). ``odin-mj paths --seed`` is its old spelling (still taken, with a note).
- ``--seconds T``: simulated seconds of every mission (mission, compare, benchmark: 600 s, the
  length of every documented result); rollout's script is shorter (its own default).
- ``--out DIR``, ``--workers N``, ``--no-progress``, ``--json``, ``--no-video``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterable

from odin_mj.perception.sonar import DIAGONAL_RULES
from odin_mj.sim import limits
from odin_mj.sim.limits import Cap

#: Largest current accepted (m/s per axis): three times ODIN's top speed.
MAX_CURRENT_MPS = 1.0
#: Simulated seconds of a mission by default (mission, compare, benchmark): the length of every
#: mission, comparison and benchmark result the README and docs/results/ report.
MISSION_SECONDS = 600.0
#: How long the camera loses the target in the ``--lose-target T`` fault (s).
BLACKOUT_S = 20.0


def one_line(text: object) -> str:
    """`text` on one line (an error message is one stderr line)."""
    return " ".join(str(text).split()) or "unknown error"


def shown_default(value: object) -> str:
    """How an option's default reads in its help: on / off for a switch, none for an empty list."""
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, (list, tuple)) and not value:
        return "none"
    return str(value)


class Parser(argparse.ArgumentParser):
    """argparse with errors on one line (`odin-mj <command>: error: <message>`, status 2), and
    every option's default at the end of its help: "(default: ...)" is appended to each option
    added with a default other than None; an option whose default is None says in its own help
    what happens without it."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {one_line(message)}\n")

    def add_argument(self, *args, **kwargs) -> argparse.Action:  # noqa: ANN002, ANN003
        action = super().add_argument(*args, **kwargs)
        help_text = action.help or ""
        if (
            action.option_strings
            and action.default not in (None, argparse.SUPPRESS)
            and help_text != argparse.SUPPRESS
            and "(default:" not in help_text
        ):
            shown = shown_default(action.default).replace("%", "%%")
            action.help = f"{help_text} (default: {shown})".lstrip()
        return action


class Renamed(argparse.Action):
    """An option's old spelling: sets the new option's value, and says on one stderr line that
    it is now spelt `new`. Hidden from the help, which names each option once."""

    def __init__(self, option_strings: list[str], dest: str, new: str, **kwargs) -> None:  # noqa: ANN003
        super().__init__(
            option_strings, dest, default=argparse.SUPPRESS, help=argparse.SUPPRESS, **kwargs
        )
        self.new = new

    def __call__(self, parser, namespace, values, option_string=None) -> None:  # noqa: ANN001
        print(f"{parser.prog}: note: {option_string} is now {self.new}", file=sys.stderr)
        setattr(namespace, self.dest, values)


def add_renamed(parser: argparse.ArgumentParser, old: str, new: argparse.Action) -> None:
    """Take `old` as a hidden spelling of the option `new` (an action of `parser`)."""
    parser.add_argument(
        old,
        action=Renamed,
        dest=new.dest,
        type=new.type,
        metavar=new.metavar,
        new=new.option_strings[0],
    )


# --- argument types: each raises argparse.ArgumentTypeError with what is wrong -------------


def number(text: str) -> float:
    """A finite float."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None


def positive_float(text: str) -> float:
    value = number(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return value


def time_point(text: str) -> float:
    """A time of a run (s), >= 0."""
    value = number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a time >= 0 s, got {text!r}")
    return value


def positive_int(text: str) -> int:
    value = integer(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def nonnegative_int(text: str) -> int:
    value = integer(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}")
    return value


def bounded(kind, low: float, high: float):  # noqa: ANN001, ANN201
    """`kind` (a type above) further limited to [low, high]."""

    def parse(text: str):  # noqa: ANN202
        value = kind(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be in [{low:g}, {high:g}], got {text!r}")
        return value

    parse.__name__ = kind.__name__  # argparse names the type in its "invalid ... value" errors
    return parse


def capped(kind, low: float, cap: Cap):  # noqa: ANN001, ANN201
    """`kind` (a type above) at least `low` and at most `cap`, whose reason the error gives:
    "argument --seconds: 1e+300 is above the cap of 86400 s (one simulated day, ...)"."""

    def parse(text: str):  # noqa: ANN202
        value = kind(text)
        if value < low:
            raise argparse.ArgumentTypeError(f"must be at least {low:g}, got {text!r}")
        if value > cap.value:
            raise argparse.ArgumentTypeError(f"{text} is above {cap.describe()}")
        return value

    parse.__name__ = kind.__name__
    return parse


def vector3(text: str) -> tuple[float, float, float]:
    """VX,VY,VZ: a current (m/s, world frame), each a finite number within MAX_CURRENT_MPS."""
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected three numbers VX,VY,VZ in m/s, got {text!r}")
    values = tuple(bounded(number, -MAX_CURRENT_MPS, MAX_CURRENT_MPS)(v) for v in parts)
    return values  # type: ignore[return-value]


def key_json_value(text: str) -> tuple[str, object]:
    """FIELD=JSON: a config field's name and its value."""
    key, sep, value = text.partition("=")
    if not sep or not key.isidentifier():
        raise argparse.ArgumentTypeError(f"expected FIELD=JSON, got {text!r}")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        raise argparse.ArgumentTypeError(f"value of {key} is not JSON: {value!r}") from None
    except RecursionError:  # JSON nested deeper than Python's parser goes
        raise argparse.ArgumentTypeError(f"value of {key} is nested too deeply") from None


# --- the shared options ---------------------------------------------------------------------


def add_seed(parser: argparse.ArgumentParser, what: str = "the run's seed") -> None:
    parser.add_argument("--seed", type=nonnegative_int, default=0, help=what)


def add_seeds(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--seeds",
        type=capped(positive_int, 1, limits.SEEDS),
        default=1,
        metavar="K",
        help="how many seeds: each mission runs with seeds 0..K-1 (seed 0 starts at the path's "
        "t = 0, the others at a random cruising point)",
    )


def add_path_seed(
    parser: argparse.ArgumentParser, default: int | None, what: str
) -> argparse.Action:
    """``--path-seed``: the random paths' generator seed (`what`: its use in this command)."""
    return parser.add_argument("--path-seed", type=nonnegative_int, default=default, help=what)


def add_mission_seconds(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--seconds",
        type=capped(positive_float, 0.0, limits.MISSION_SECONDS),
        default=MISSION_SECONDS,
        help="simulated seconds of each mission, at least one behavior period, at most "
        f"{limits.MISSION_SECONDS.value:g}",
    )


def add_out(parser: argparse.ArgumentParser, default: str | None, what: str = "") -> None:
    """``--out``: the output folder, `default` (None: required; `what` names its files)."""
    text = "output folder" + (f": {what}" if what else "")
    if default is None:
        parser.add_argument("--out", required=True, help=text)
    else:
        parser.add_argument("--out", default=default, help=text)


def add_workers(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--workers",
        type=capped(positive_int, 1, limits.WORKERS),
        default=2,
        help="processes run in parallel (the project's machines have 2 cores; at most 4 per "
        f"core, here {limits.WORKERS.value:g})",
    )


def add_batch(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument(
        "--batch",
        type=capped(positive_int, 1, limits.LOCKSTEP),
        default=None,
        help=f"{what} one worker runs in lockstep, their vehicles stepped together (default: a "
        f"worker's share, at most {limits.LOCKSTEP.value:g}); results do not depend on it",
    )


def add_no_progress(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def add_json(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def add_no_video(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--no-video", action="store_true", help="no MP4 (faster)")


def add_weights(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--weights", default=None, help="folder of learnt weights (default: the shipped ones)"
    )


def add_water(parser: argparse.ArgumentParser, levels: Iterable[str]) -> None:
    """``--water LEVEL``: the water and light the camera sees through (`levels`: the names of
    ``odin_mj.perception.water.WATER_LEVELS``, passed in so that this module imports none of
    the perception); docs/water.md."""
    parser.add_argument(
        "--water",
        choices=list(levels),
        default="clear",
        help="the water and light the camera sees through: fog, per-pixel absorption and a "
        "light level (docs/water.md); clear is the paper's ideal pool; a level other than "
        "clear replaces --realistic-sensors' camera turbidity",
    )
    parser.add_argument(
        "--water-restoration",
        action="store_true",
        help="undo the water's colour cast before the detector's colour segmentation, at a "
        "ladder of ranges checked against each blob's size (docs/water.md, Restoration); "
        "nothing to undo in clear water; off: the frame as it is (default: off)",
    )


def add_sonar_diagonals(parser: argparse.ArgumentParser) -> None:
    """``--sonar-diagonals``: ``PerceptionConfig.sonar_diagonals`` (docs/obstacles.md)."""
    parser.add_argument(
        "--sonar-diagonals",
        choices=list(DIAGONAL_RULES),
        default="activation",
        help="Table I's codification of the 45-degree sonar beams: activation (as built: the "
        "activation only) or unexplained (a return no axis beam explains as one wall also "
        "enters the centre; docs/obstacles.md) (default: activation)",
    )


def add_target_gate(parser: argparse.ArgumentParser) -> None:
    """``--target-gate``: ``PerceptionConfig.target_gate`` (docs/lookalike.md)."""
    parser.add_argument(
        "--target-gate",
        action="store_true",
        help="gate the detector's blobs by the track's prediction (position, size, speed), for "
        "scenes with something else of the target's colour (docs/lookalike.md); off: the "
        "largest blob is the target, as in the paper (default: off)",
    )


def check_video_tools() -> None:
    """The encoder exists (an MP4 is written at the end of a run: check it at the start)."""
    try:
        import imageio_ffmpeg
        import mediapy  # noqa: F401

        imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError) as exc:
        raise OSError(f"no video encoder ({exc}); pass --no-video") from None
