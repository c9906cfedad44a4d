"""Output folders and crash-safe writes for the commands.

`prepare_output_dir` creates (or checks) a command's `--out` folder before any long work, so a
folder that cannot be written ends the command at once instead of throwing a finished run away.
The `atomic_*` helpers write a file under a temporary name in the same folder, flush it to disk
and move it into place with `os.replace`: a reader (or a run killed half-way) sees either the
old file or the new one, never a half-written file under the real name.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any


def prepare_output_dir(path: str | os.PathLike) -> Path:
    """Create `path` (and its parents) if needed and check that files can be written there.

    The current folder itself (``--out ''`` or ``--out .``) is refused: a command's outputs
    would be strewn among whatever is there, and another run into it would mix with them.

    Raises:
        ValueError: `path` is empty or the current folder.
        OSError: the folder cannot be created (e.g. a path under a regular file, or in a
            read-only place) or is not writable; the message names the folder.
    """
    if not str(path):
        raise ValueError("the output folder is empty: name a folder (e.g. --out runs/NAME)")
    path = Path(path)
    if path.resolve() == Path.cwd().resolve():
        raise ValueError(
            f"the output folder {str(path)!r} is the current folder: name a folder of its own "
            "(e.g. --out runs/NAME)"
        )
    if path.exists() and not path.is_dir():
        raise NotADirectoryError(f"output folder {path} exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OSError(f"cannot create output folder {path}: {exc.strerror or exc}") from None
    # The permission bits do not say everything (root, read-only mounts, ACLs): try it.
    try:
        fd, probe = tempfile.mkstemp(dir=path, prefix=".odin-mj-probe.", suffix=".tmp")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OSError(f"cannot write into output folder {path}: {exc.strerror or exc}") from None
    return path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path beside `path` (same suffix, so writers that pick the format from the
    name still do) that is moved onto `path` when the block ends without an exception and
    removed when it raises."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        with open(tmp_path, "rb+") as fh:  # what the writer wrote is on disk before the rename
            os.fsync(fh.fileno())
        os.chmod(tmp_path, 0o644)  # mkstemp makes it private (0600); outputs are data files
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w") -> Iterator[IO[Any]]:
    """`open(path, mode)` ("w" or "wb") through `atomic_path`: for outputs written in pieces."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open writes whole files: mode 'w' or 'wb', got {mode!r}")
    with atomic_path(path) as tmp:
        with open(tmp, mode, **({} if "b" in mode else {"encoding": "utf-8"})) as fh:
            yield fh


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write `data` to `path` atomically; return the path."""
    with atomic_open(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write `text` (UTF-8) to `path` atomically; return the path."""
    with atomic_open(path, "w") as fh:
        fh.write(text)
    return Path(path)


def atomic_write_json(path: str | os.PathLike, payload: Any, **dumps_kwargs: Any) -> Path:
    """Write `json.dumps(payload, **dumps_kwargs)` to `path` atomically; return the path.

    The text is made before the file is opened, so a payload that cannot be serialised leaves
    nothing behind."""
    return atomic_write_text(path, json.dumps(payload, **dumps_kwargs))


def atomic_savefig(fig: Any, path: str | os.PathLike, **kwargs: Any) -> Path:
    """`fig.savefig(path, **kwargs)` atomically (the format from `path`'s suffix)."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, **kwargs)
    return Path(path)
