"""Where an output came from: the package, its commit, the libraries and the command.

Every JSON a command writes (metrics.json, convergence.json, benchmark.json, compare.json,
sweep.json, the soak's and the bench's reports) carries ``provenance()`` under a top-level
"provenance" key, and every Markdown table ends with ``footer(...)``, one line. So a number in
a results page can be traced to the code and the command that made it, and rerun.

None of it is a result: the same run from another checkout, another folder or another day
gives other values here and the same numbers everywhere else (``training/bitwise_ab.py`` drops
the key and the footer line). Nothing here may end a run: a commit that cannot be read (an
installed wheel, no git, a slow file system) is None.
"""

from __future__ import annotations

import importlib.metadata
import platform
import shlex
import subprocess
import sys
from pathlib import Path
from typing import Any

import odin_mj

__all__ = ["FOOTER_PREFIX", "footer", "git_commit", "process_command", "provenance"]

#: The first word of a Markdown table's provenance line (``footer``).
FOOTER_PREFIX = "Provenance:"
#: Seconds one git call may take before the commit is given up as unknown.
GIT_TIMEOUT_S = 2.0
#: The libraries whose versions decide the numbers (distribution names).
LIBRARIES = {"mujoco": "mujoco", "dm_control": "dm-control", "numpy": "numpy"}


def _version(distribution: str) -> str | None:
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return None


def package_version() -> str:
    """The installed package's version (its metadata), else the source tree's."""
    return _version("odin-mj") or odin_mj.__version__


def _git(root: Path, *args: str) -> str | None:
    try:
        done = subprocess.run(
            ["git", "-C", str(root), *args],
            capture_output=True,
            text=True,
            timeout=GIT_TIMEOUT_S,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def git_commit() -> dict[str, Any]:
    """{"commit": 40-hex HEAD, "dirty": tracked files changed} of the checkout the package
    runs from; both None when it is not a checkout's own tree (an installed wheel, even one
    installed inside some other repository's folder), or git is missing or too slow."""
    root = Path(odin_mj.__file__).resolve().parent.parent
    top = _git(root, "rev-parse", "--show-toplevel")
    if top is None or Path(top).resolve() != root:
        return {"commit": None, "dirty": None}
    commit = _git(root, "rev-parse", "HEAD")
    status = _git(root, "status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": None if status is None else bool(status)}


def process_command(argv: list[str] | None = None) -> dict[str, str]:
    """How the process was started: {"interface": "cli" or "python API", "command": ...}.

    From the command line (the ``odin-mj`` script or ``python -m odin_mj.cli``) the command is
    what a user types again, the script's folder left out; otherwise ``shlex.join`` of the
    process's arguments as they are (a script and its arguments, or ``python -c``)."""
    argv = list(sys.argv if argv is None else argv)
    first = Path(argv[0]) if argv and argv[0] else None
    if first is not None and first.name in ("odin-mj", "odin-mj.exe"):
        return {"interface": "cli", "command": shlex.join(["odin-mj", *argv[1:]])}
    cli_main = Path(odin_mj.__file__).resolve().parent / "cli" / "__main__.py"
    if first is not None and first.suffix == ".py" and first.resolve() == cli_main:
        return {
            "interface": "cli",
            "command": shlex.join(["python", "-m", "odin_mj.cli", *argv[1:]]),
        }
    if not argv or argv[0] in ("", "-c"):  # the interpreter alone, or python -c
        argv = ["python", *(["-c"] if argv else []), *argv[1:]]
    return {"interface": "python API", "command": shlex.join(argv)}


def provenance(seed: int | None = None, fingerprint: str | None = None) -> dict[str, Any]:
    """The record of module docstring: the package version, its git commit and whether the
    tree was dirty (None outside a checkout), the MuJoCo, dm_control, numpy and Python
    versions, the command, and the run's seed and trial-spec fingerprint (``TrainConfig
    .fingerprint``) where the output has one (None where not)."""
    return {
        "odin_mj": package_version(),
        **git_commit(),
        **{name: _version(dist) for name, dist in LIBRARIES.items()},
        "python": platform.python_version(),
        **process_command(),
        "seed": seed,
        "fingerprint": fingerprint,
    }


def footer(record: dict[str, Any]) -> str:
    """One Markdown line of a ``provenance()`` record, for the end of a table's file."""
    commit = record.get("commit")
    where = (
        "no git checkout"
        if commit is None
        else f"commit {commit[:12]}" + (" (uncommitted changes)" if record.get("dirty") else "")
    )
    return (
        f"{FOOTER_PREFIX} odin-mj {record['odin_mj']}, {where}, MuJoCo {record['mujoco']}, "
        f"dm_control {record['dm_control']}, numpy {record['numpy']}, Python {record['python']}; "
        f"`{record['command']}`."
    )
