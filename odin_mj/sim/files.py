"""Reading the files the program is given: regular files only, of a bounded size, parsed whole.

Every file odin-mj reads from a user's path (weights, target paths, a run folder's JSON) goes
through ``read_regular``, so a path that names something other than a file fails at once with
a message instead of hanging or filling memory: a symlink is followed and what it points to is
checked; a device (``/dev/zero`` reads without end), a FIFO (opening one for reading waits for
a writer), a socket or a folder is refused. The file is opened with ``O_NONBLOCK`` so the open
itself cannot wait, then ``fstat`` of the open descriptor decides (no race between a check
and the open), and at most the caller's bound is read, also for a file that grows meanwhile.

``read_json`` adds the JSON of a run folder's files: UTF-8, valid JSON, nested at most
``MAX_JSON_DEPTH`` levels, and an object at the top level. Every refusal is a
``FileRejected``, a ``ValueError``, which the command line reports as one line, exit status 2.

This module sits in the lowest layer because the learning core reads weights files too; it
imports nothing of MuJoCo.
"""

from __future__ import annotations

import json
import os
import stat
from typing import Any

__all__ = [
    "MAX_CONVERGENCE_BYTES",
    "MAX_JSON_DEPTH",
    "MAX_SPEC_BYTES",
    "MAX_TRACE_BYTES",
    "FileRejected",
    "check_regular",
    "json_depth",
    "parse_json",
    "read_json",
    "read_regular",
]

#: The deepest nesting of JSON objects and lists a file may have. The program's own files
#: nest at most 6 levels (a checkpoint's header.json: payload, learners, DOF, replay, array);
#: a deeper document is not one of them, and recursion over it could exhaust Python's stack.
MAX_JSON_DEPTH = 64

# The bounds of a run folder's JSON files, bytes, each far above what the program writes and
# small enough to parse in memory. (The other kinds' bounds stand beside their readers:
# checkpoints in odin_mj.learning.checkpoint, the mission's weights in odin_mj.behavior.agent,
# target paths in odin_mj.tasks.paths.)
#: spec.json and trial_KK.spec.json (1 MiB): the default spec's is 1.1 KB, learner overrides
#: of long tuples add a few KB.
MAX_SPEC_BYTES = 1024**2
#: convergence.json (256 MiB): about 150 bytes a trial and episode (the shipped runs of 13
#: trials of 8 episodes: 20 KB), so 1,000 trials of 1,000 episodes (150 MB) fit.
MAX_CONVERGENCE_BYTES = 256 * 1024**2
#: A training trace, trials/trace_KK_epEE.json (64 MiB): one row of five numbers a period,
#: about 70 bytes (Fig. 9's episode of 1,000 periods, renders/learning/: 70-82 KB), so some
#: 900,000 periods fit.
MAX_TRACE_BYTES = 64 * 1024**2

_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)
_OPEN_FLAGS = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)


class FileRejected(ValueError):
    """A file that is not a regular file, is larger than its kind allows, or does not parse as
    its kind."""


def read_regular(path: str | os.PathLike[str], max_bytes: int, what: str) -> bytes:
    """The bytes of the regular file ``path`` (a symlink followed), at most ``max_bytes``.

    ``what`` names the kind of file in messages (e.g. "checkpoint file"). Raises
    ``FileNotFoundError`` where nothing is at ``path`` (a dangling symlink included) and
    ``FileRejected`` for anything else that is wrong: not a regular file (what it is instead),
    larger than ``max_bytes``, or unreadable (permissions, I/O)."""
    name = os.fspath(path)
    try:
        fd = os.open(name, _OPEN_FLAGS)
    except FileNotFoundError:
        raise FileNotFoundError(f"{what} not found: {name}") from None
    except OSError as exc:  # a socket (ENXIO), permissions, a symlink loop
        raise FileRejected(f"{name}: cannot open the {what} ({exc.strerror or exc})") from None
    with open(fd, "rb") as fh:  # owns fd from here: closed on every way out
        _check_kind_and_size(name, os.fstat(fd), max_bytes, what)
        try:
            data = fh.read(max_bytes + 1)
        except OSError as exc:
            raise FileRejected(f"{name}: cannot read the {what} ({exc.strerror or exc})") from None
    if len(data) > max_bytes:  # it grew since fstat
        raise FileRejected(f"{name}: more than a {what} may have ({max_bytes} bytes)")
    return data


def check_regular(path: str | os.PathLike[str], max_bytes: int, what: str) -> None:
    """What ``read_regular`` checks, without reading: a file's kind (a symlink followed) and
    size from ``os.stat``, which opens nothing, so a FIFO cannot make it wait. For a bound
    tighter than the reader's own (a reader that re-checks on opening)."""
    name = os.fspath(path)
    try:
        info = os.stat(name)
    except FileNotFoundError:
        raise FileNotFoundError(f"{what} not found: {name}") from None
    except OSError as exc:
        raise FileRejected(f"{name}: cannot read the {what} ({exc.strerror or exc})") from None
    _check_kind_and_size(name, info, max_bytes, what)


def _check_kind_and_size(name: str, info: os.stat_result, max_bytes: int, what: str) -> None:
    if not stat.S_ISREG(info.st_mode):
        kind = next((k for test, k in _KINDS if test(info.st_mode)), "not a regular file")
        raise FileRejected(f"{name} is {kind}, not a {what}")
    if info.st_size > max_bytes:
        raise FileRejected(
            f"{name}: {info.st_size} bytes is more than a {what} may have ({max_bytes} bytes)"
        )


def json_depth(tree: Any) -> int:
    """How deeply the lists and dicts of a parsed JSON value nest (0 for a scalar); iterative,
    so any depth is measured without recursion."""
    deepest, stack = 0, [(tree, 1)]
    while stack:
        node, depth = stack.pop()
        children = (
            node.values() if isinstance(node, dict) else node if isinstance(node, list) else None
        )
        if children is None:
            continue
        deepest = max(deepest, depth)
        stack.extend((child, depth + 1) for child in children)
    return deepest


def parse_json(raw: bytes, source: str, what: str) -> Any:
    """``raw`` as UTF-8 JSON nested at most ``MAX_JSON_DEPTH`` levels; ``FileRejected`` naming
    ``source`` otherwise. NaN and Infinity are read as Python's ``json`` writes them."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise FileRejected(f"{source}: not a UTF-8 text file (a {what} is JSON)") from None
    try:
        tree = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FileRejected(f"{source}: not valid JSON, truncated or corrupt ({exc})") from None
    except RecursionError:  # the C decoder's own limit, near Python's recursion limit
        raise FileRejected(f"{source}: JSON nested too deeply for a {what}") from None
    if json_depth(tree) > MAX_JSON_DEPTH:
        raise FileRejected(
            f"{source}: JSON nested more than {MAX_JSON_DEPTH} levels deep, not a {what}"
        )
    return tree


def read_json(path: str | os.PathLike[str], max_bytes: int, what: str) -> dict[str, Any]:
    """The JSON object of the regular file ``path`` (``read_regular`` and ``parse_json``): a
    run folder's files are objects at the top level. ``FileNotFoundError`` where there is no
    file, ``FileRejected`` for any other fault (another JSON type named)."""
    tree = parse_json(read_regular(path, max_bytes, what), os.fspath(path), what)
    if not isinstance(tree, dict):
        raise FileRejected(
            f"{os.fspath(path)}: not a {what} (a JSON {_json_type(tree)}, not an object)"
        )
    return tree


def _json_type(value: Any) -> str:
    if isinstance(value, dict):
        return "object"
    if isinstance(value, list):
        return "array"
    if isinstance(value, str):
        return "string"
    if isinstance(value, bool):
        return "boolean"
    return "null" if value is None else "number"
