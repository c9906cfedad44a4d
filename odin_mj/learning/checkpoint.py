"""Checkpoint files of the neural Q-learners: a checksummed npz archive with a JSON header.

A checkpoint stores one *payload*: a tree of dicts (string keys), lists, strings, numbers,
booleans, None and numpy arrays (what ``NeuralQLearner.checkpoint()`` and the behaviors'
``save()`` build). Reading one never unpickles anything: arrays are read with
``numpy.load(..., allow_pickle=False)`` and the rest is JSON.

Format (version 2), the specification
-------------------------------------
A file is three parts, back to back::

    ODIN-NQL-CHECKPOINT v2\\n              the magic line (23 bytes, ASCII)
    <64 lowercase hex digits>\\n          SHA-256 of the body that follows (65 bytes)
    <body>                                 an uncompressed zip archive, readable by numpy.load

The body holds:

* ``header.json``: UTF-8 JSON object ``{"format": "odin-nql-checkpoint", "format_version": 2,
  "payload": TREE}``. TREE is the payload with every array replaced by the object
  ``{"__ndarray__": NAME}``; floats are written as Python's ``json`` writes them (shortest
  repr, so they read back bit for bit; a non-finite float as ``NaN``/``Infinity``).
* ``NAME.npy`` for every array: an NPY file (numpy.lib.format, no object dtypes), NAME the
  array's path in the payload with "/" between keys and list indices, e.g.
  ``learners/x/network/0`` (W1 of DOF x's learner).

Zip members carry a fixed date (1980-01-01) and appear in the order header.json, then the
arrays as met walking the payload (dicts in insertion order), so the same payload always
gives the same bytes (training's resume test compares checkpoint files byte for byte).

On reading, the payload comes back as dicts, lists (tuples come back as lists), Python numbers
and strings, and numpy arrays of the stored dtype and shape; numpy scalars and torch tensors
passed to ``write_checkpoint`` come back as Python numbers and numpy arrays.

To inspect a file by hand::

    raw = open(path, "rb").read()
    npz = numpy.load(io.BytesIO(raw[88:]), allow_pickle=False)   # 23 + 65 header bytes
    json.loads(npz["header.json"]); npz["learners/x/network/0"]

Writing is atomic: a temporary file in the target folder (mode 0644), fsync'd, then moved over
the target with ``os.replace``, so a crash never leaves a half-written checkpoint under the
name.

Version 1 (``ODIN-NQL-CHECKPOINT v1``, the same two header lines before a ``torch.save``
archive) is still read, through torch imported only then, with ``torch.load(weights_only=True)``
(no code is unpickled); tensors come back as numpy arrays. ``training/convert_checkpoint.py``
rewrites such files in version 2.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from odin_mj.sim.files import FileRejected, parse_json, read_regular

__all__ = ["WeightsError", "copy_into", "network_arrays", "read_checkpoint", "write_checkpoint"]

MAGIC = b"ODIN-NQL-CHECKPOINT v2\n"
FORMAT_VERSION = 2
_LEGACY_MAGIC = b"ODIN-NQL-CHECKPOINT v1\n"
_DIGEST_LEN = 64
_HEADER_MEMBER = "header.json"
_FORMAT_NAME = "odin-nql-checkpoint"
_ARRAY_KEY = "__ndarray__"
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # the earliest a zip can hold: no wall-clock in the bytes


class WeightsError(ValueError):
    """A checkpoint file is missing, truncated, corrupt or does not match the expected model."""


def copy_into(dest: np.ndarray, src: Any) -> None:
    """Copy an array of exactly ``dest``'s shape into ``dest``; ``ValueError`` otherwise."""
    arr = np.asarray(src)
    if arr.shape != dest.shape:
        raise ValueError(f"shape {tuple(arr.shape)} != expected {dest.shape}")
    dest[...] = arr


def network_arrays(saved: Any) -> list[Any]:
    """A learner state's saved weights as the list W1, b1, W2, b2, ... (its layout 2), also
    from layout 1's torch.nn.Sequential state_dict (version-1 files), whose Linear layers sit
    at every other module index ("0.weight", "0.bias", "2.weight", ...)."""
    if not isinstance(saved, dict):
        return list(saved)
    try:
        layers = sorted({int(k.split(".", 1)[0]) for k in saved})
    except ValueError:
        raise ValueError(f"unexpected network keys {sorted(saved)}") from None
    names = [f"{i}.{p}" for i in layers for p in ("weight", "bias")]
    if set(names) != set(saved):
        raise ValueError(f"unexpected network keys {sorted(saved)}")
    return [saved[n] for n in names]


# -- writing ---------------------------------------------------------------------------------
def write_checkpoint(path: str | os.PathLike[str], payload: dict[str, Any]) -> None:
    """Write ``payload`` to ``path`` atomically in the format above (version 2).

    ``TypeError`` for a value the format cannot hold (a non-string dict key, an object array,
    another type), before anything is written."""
    path = Path(path)
    body = _encode_body(payload)
    digest = hashlib.sha256(body).hexdigest().encode()
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(MAGIC + digest + b"\n" + body)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes it private (0600); a checkpoint is a data file
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _encode_body(payload: dict[str, Any]) -> bytes:
    if not isinstance(payload, dict):
        raise TypeError(f"a checkpoint payload is a dict, got {type(payload).__name__}")
    arrays: dict[str, np.ndarray] = {}
    tree = _encode(payload, [], arrays)
    header = {"format": _FORMAT_NAME, "format_version": FORMAT_VERSION, "payload": tree}
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_STORED) as archive:
        archive.writestr(_member(_HEADER_MEMBER), json.dumps(header, indent=1).encode())
        for name, arr in arrays.items():
            npy = io.BytesIO()
            np.lib.format.write_array(npy, arr, allow_pickle=False)
            archive.writestr(_member(name + ".npy"), npy.getvalue())
    return buffer.getvalue()


def _member(name: str) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
    info.compress_type = zipfile.ZIP_STORED
    info.external_attr = 0o644 << 16
    return info


def _encode(obj: Any, where: list[str], arrays: dict[str, np.ndarray]) -> Any:
    """The JSON tree of ``obj``, its arrays moved into ``arrays`` under their path names."""
    here = "/".join(where) or "<payload>"
    if isinstance(obj, dict):
        if set(obj) == {_ARRAY_KEY}:
            raise TypeError(f"{here}: a dict whose only key is {_ARRAY_KEY!r} is reserved")
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str):
                raise TypeError(f"{here}: dict keys must be strings, got {k!r}")
            out[k] = _encode(v, [*where, k], arrays)
        return out
    if isinstance(obj, (list, tuple)):
        return [_encode(v, [*where, str(i)], arrays) for i, v in enumerate(obj)]
    if type(obj).__module__.split(".")[0] == "torch" and hasattr(obj, "detach"):
        obj = obj.detach().cpu().numpy()  # a torch tensor (payloads built before version 2)
    if isinstance(obj, np.ndarray):
        if obj.dtype.hasobject:
            raise TypeError(f"{here}: object arrays cannot be stored without pickling")
        name = "/".join(where)
        if name in arrays:  # keys containing "/" could collide; the name need only be unique
            name = f"{name}#{len(arrays)}"
        arrays[name] = obj  # serialised before write_checkpoint returns: no copy needed
        return {_ARRAY_KEY: name}
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj)
    if obj is None or isinstance(obj, str):
        return obj
    raise TypeError(f"{here}: cannot store a {type(obj).__name__} in a checkpoint")


# -- reading ---------------------------------------------------------------------------------
#: The largest checkpoint file read, bytes (4 GiB). A trial checkpoint carries its replay
#: databases, 72 bytes a transition per DOF (three state inputs): the presets' 10,000 write
#: 2.2 MB, and the learner's config accepts at most 10,000,000 transitions: 2.2 GB for three
#: DOFs; the shipped weights (no replay) are 125 and 131 KiB. A larger file is no
#: checkpoint the program wrote: the bound keeps a wrong path from filling memory.
MAX_CHECKPOINT_BYTES = 4 * 1024**3
#: The most zip members a checkpoint may hold (10,000): header.json and one per array; the
#: shipped files hold 28 (three DOFs of nine: a two-layer network's six arrays, its target
#: network's and Adam's two moments), a trial checkpoint of the presets 37 (the replay
#: database's five arrays in place of Adam's); each further hidden layer adds two a DOF.
MAX_MEMBERS = 10_000
#: The largest header.json member, bytes (16 MiB): the shipped ones are 7.0 and 7.1 KB (the
#: configuration, the generators' states and the metadata; every array is a member of its own).
MAX_HEADER_BYTES = 16 * 1024**2


def read_checkpoint(
    path: str | os.PathLike[str], max_bytes: int = MAX_CHECKPOINT_BYTES
) -> dict[str, Any]:
    """Read a file written by ``write_checkpoint`` (or a version-1 file, see above).

    ``WeightsError`` naming the file and the fault for a missing, unreadable, truncated or
    corrupt file, one that is not an odin-mj checkpoint, one that is not a regular file (a
    device, a FIFO, a folder: ``odin_mj.sim.files.read_regular``) or is larger than
    ``max_bytes``. The archive is checked before any member is read: at most ``MAX_MEMBERS``
    members, every one stored uncompressed (as written) and together no larger than the
    archive, header.json at most ``MAX_HEADER_BYTES`` and nested at most ``MAX_JSON_DEPTH``
    levels, every NPY header's shape and dtype accounting for exactly its member's bytes."""
    path = Path(path)
    try:
        raw = read_regular(path, max_bytes, "checkpoint file")
    except FileNotFoundError:
        raise WeightsError(f"{path}: checkpoint file not found") from None
    except FileRejected as exc:
        raise WeightsError(str(exc)) from None
    if raw.startswith(_LEGACY_MAGIC):
        return _read_legacy(path, raw)
    if not raw.startswith(MAGIC):
        if not raw:
            raise WeightsError(f"{path}: empty file, not a checkpoint (truncated to 0 bytes?)")
        if MAGIC.startswith(raw):
            raise WeightsError(f"{path}: truncated checkpoint ({len(raw)} bytes)")
        raise WeightsError(
            f"{path}: not an odin-mj NQL checkpoint (bad header: expected the line "
            f"{MAGIC.decode().strip()!r})"
        )
    body = _checked_body(path, raw, len(MAGIC))
    try:
        return _decode_body(body, str(path))
    except Exception as exc:  # a well-checksummed body that does not parse (zipfile, numpy
        # and json raise several types): written wrongly, or made so on purpose
        raise WeightsError(f"{path}: checkpoint payload unreadable ({exc})") from exc


def _checked_body(path: Path, raw: bytes, magic_len: int) -> bytes:
    """The payload after a magic line of ``magic_len`` bytes and the SHA-256 line, checked."""
    header_len = magic_len + _DIGEST_LEN + 1
    if len(raw) < header_len:
        raise WeightsError(f"{path}: truncated checkpoint ({len(raw)} bytes)")
    digest = raw[magic_len : header_len - 1].decode(errors="replace")
    body = raw[header_len:]
    if hashlib.sha256(body).hexdigest() != digest:
        raise WeightsError(
            f"{path}: checkpoint is truncated or corrupt (checksum mismatch, {len(body)} bytes "
            "of payload)"
        )
    return body


def _checked_members(archive: zipfile.ZipFile, body_len: int) -> dict[str, zipfile.ZipInfo]:
    """The archive's members by name, once their count and declared sizes are checked (what a
    member inflates to is known from its ZipInfo before a byte of it is read)."""
    infos = archive.infolist()
    if len(infos) > MAX_MEMBERS:
        raise ValueError(f"{len(infos)} archive members, at most {MAX_MEMBERS}")
    for info in infos:
        if info.compress_type != zipfile.ZIP_STORED or info.file_size != info.compress_size:
            raise ValueError(
                f"member {info.filename!r} is compressed ({info.compress_size} bytes declared "
                f"to inflate to {info.file_size}); checkpoints store members uncompressed"
            )
    total = sum(info.file_size for info in infos)
    if total > body_len:
        raise ValueError(f"members declare {total} bytes, more than the {body_len} archive")
    members = {info.filename: info for info in infos}
    if len(members) != len(infos):
        raise ValueError("repeated archive member names")
    return members


def _decode_body(body: bytes, source: str) -> dict[str, Any]:
    with zipfile.ZipFile(io.BytesIO(body)) as archive:
        members = _checked_members(archive, len(body))
        info = members.get(_HEADER_MEMBER)
        if info is None:
            raise ValueError(f"no {_HEADER_MEMBER} member")
        if info.file_size > MAX_HEADER_BYTES:
            raise ValueError(
                f"{_HEADER_MEMBER} is {info.file_size} bytes, at most {MAX_HEADER_BYTES}"
            )
        header = parse_json(archive.read(info), f"{source} [{_HEADER_MEMBER}]", "checkpoint header")
        if (
            not isinstance(header, dict)
            or header.get("format") != _FORMAT_NAME
            or header.get("format_version") != FORMAT_VERSION
        ):
            raise ValueError("unsupported checkpoint format")
        payload = _decode(header.get("payload"), lambda name: _read_array(archive, members, name))
    if not isinstance(payload, dict):
        raise ValueError("the payload is not a dict")
    return payload


def _read_array(archive: zipfile.ZipFile, members: dict[str, zipfile.ZipInfo], name: Any) -> Any:
    """Member ``name``.npy as an array, its NPY header checked against the member's size."""
    info = members.get(f"{name}.npy") if isinstance(name, str) else None
    if info is None:
        raise ValueError(f"no array member {name!r}")
    data = archive.read(info)
    stream = io.BytesIO(data)
    version = np.lib.format.read_magic(stream)
    if version == (1, 0):  # what write_array writes for every dtype a checkpoint holds
        shape, _fortran, dtype = np.lib.format.read_array_header_1_0(stream)
    elif version == (2, 0):  # a header over 64 KiB
        shape, _fortran, dtype = np.lib.format.read_array_header_2_0(stream)
    else:
        raise ValueError(f"member {name!r}: NPY version {version}")
    if dtype.hasobject:
        raise ValueError(f"member {name!r}: object arrays are not read (no unpickling)")
    if any(n < 0 for n in shape):
        raise ValueError(f"member {name!r}: negative shape {shape}")
    declared = math.prod(shape) * dtype.itemsize
    if stream.tell() + declared != len(data):
        raise ValueError(
            f"member {name!r} declares shape {shape} of {dtype} ({declared} bytes), "
            f"holds {len(data) - stream.tell()}"
        )
    stream.seek(0)
    return np.lib.format.read_array(stream, allow_pickle=False)


def _decode(obj: Any, array: Any) -> Any:
    if isinstance(obj, dict):
        if set(obj) == {_ARRAY_KEY}:
            return array(obj[_ARRAY_KEY])
        return {k: _decode(v, array) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_decode(v, array) for v in obj]
    return obj


def _read_legacy(path: Path, raw: bytes) -> dict[str, Any]:
    """A version-1 file: the same header lines, then a ``torch.save`` archive."""
    body = _checked_body(path, raw, len(_LEGACY_MAGIC))
    try:  # torch.save's archives store their members too: the same bounds, before torch reads
        with zipfile.ZipFile(io.BytesIO(body)) as archive:
            _checked_members(archive, len(body))
    except (ValueError, zipfile.BadZipFile) as exc:
        raise WeightsError(f"{path}: checkpoint payload unreadable ({exc})") from exc
    try:
        import torch  # only this old format needs it
    except ImportError:
        raise WeightsError(
            f"{path}: a version-1 (torch) checkpoint; reading it needs torch installed. "
            "Convert it once with: python training/convert_checkpoint.py FILE"
        ) from None
    try:
        payload = torch.load(io.BytesIO(body), weights_only=True)
    except Exception as exc:  # torch raises several types for unreadable archives
        raise WeightsError(f"{path}: checkpoint payload unreadable ({exc})") from exc
    if not isinstance(payload, dict) or payload.get("format_version") != 1:
        raise WeightsError(f"{path}: unsupported checkpoint format")
    payload = _untorch(payload)
    del payload["format_version"]  # version 1's container version, not part of the payload
    return payload


def _untorch(obj: Any) -> Any:
    """Torch tensors as numpy arrays, mappings as dicts, throughout a version-1 payload."""
    if isinstance(obj, dict):  # state_dicts are OrderedDicts
        return {k: _untorch(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(_untorch(v) for v in obj)
    if type(obj).__module__.split(".")[0] == "torch" and hasattr(obj, "detach"):
        return obj.detach().cpu().numpy()
    return obj
