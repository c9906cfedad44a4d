"""One live run per output folder: a run holds its folder's lock while it works.

Two commands started at once into one ``--out`` would otherwise both run and interleave their
files (two trial pools writing the same checkpoints, two benchmarks the same table). The lock
is ``fcntl.flock`` on ``<folder>/.odin-mj.lock``: the kernel releases it when its process ends,
however it ends (SIGKILL, a crash, a power cut), so a lock cannot go stale and the next run
simply takes it. The file holds the owner's PID and process start time, read only to say who
holds the folder. It is removed when the run ends, so a finished folder holds only the run's
outputs.

The lock is per process and re-entrant: a run that locks a folder it already holds (a sweep's
backend shared by its cells, a library caller running two steps of one run) goes on.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

#: The lock file's name inside the folder it guards.
LOCK_FILE = ".odin-mj.lock"

# folder (resolved) -> [open descriptor holding the flock, depth]
_held: dict[Path, list[int]] = {}


class FolderInUse(ValueError):
    """Another live run holds the folder (a ValueError: the CLI's one-line error, exit 2)."""


def process_start_time(pid: int) -> int | None:
    """The start time of process `pid` in clock ticks since boot (/proc/PID/stat's 22nd
    field), which tells a live owner from a later process that reused its PID; None where
    there is no /proc or no such process."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    # The command name (field 2) is in parentheses and may itself hold spaces or ")".
    return int(stat.rsplit(")", 1)[1].split()[19])


def _owner(path: Path) -> str:
    try:
        words = path.read_text().split()
    except OSError:
        words = []
    return f"PID {words[0]}" if words and words[0].isdigit() else "a PID not yet written"


def _acquire(folder: Path) -> int:
    path = folder / LOCK_FILE
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise FolderInUse(
                f"output folder {folder} is in use by a live run ({_owner(path)}); wait for it "
                "to end or choose another --out"
            ) from None
        # The previous owner removes the file as it lets go: a lock taken on the removed file
        # guards nothing, so take the one now under the name.
        held = os.fstat(fd)
        try:
            named = os.stat(path)
        except FileNotFoundError:
            named = None
        if named is not None and (named.st_dev, named.st_ino) == (held.st_dev, held.st_ino):
            break
        os.close(fd)
    pid = os.getpid()
    os.ftruncate(fd, 0)
    os.write(fd, f"{pid} {process_start_time(pid)}\n".encode("ascii"))
    return fd


@contextlib.contextmanager
def run_lock(folder: str | os.PathLike) -> Iterator[Path]:
    """Hold `folder`'s lock (the folder must exist) for the block; yield the folder.

    Raises:
        FolderInUse: another live process holds it; the message names the folder and that
            process's PID.
    """
    folder = Path(folder)
    key = folder.resolve()
    entry = _held.get(key)
    if entry is None:
        entry = _held[key] = [_acquire(folder), 0]
    entry[1] += 1
    try:
        yield folder
    finally:
        entry[1] -= 1
        if entry[1] == 0:
            del _held[key]
            # Removed while still held, so no other run can hold a lock on the removed file
            # unnoticed (``_acquire`` checks the name).
            with contextlib.suppress(OSError):
                os.unlink(key / LOCK_FILE)
            os.close(entry[0])
