"""Rewrite version-1 (torch) checkpoints in the current format (npz + JSON header, no pickle).

    .venv/bin/python training/convert_checkpoint.py odin_mj/weights/*.ckpt
    .venv/bin/python training/convert_checkpoint.py runs/fig11-own32/trials/*.ckpt --out DIR

Each file is read (a version-1 file through torch, ``weights_only=True``), every learner state in
it is rewritten in the current layout (``odin_mj.learning.learner.upgrade_payload``), and the
result is written, in place (atomic) or under ``--out`` with the same name, only after a check:
the written file read back must rebuild learners whose weights, target network, optimiser state,
step count, RNG state and replay database equal the original's bit for bit, and every other
entry (metadata, behavior fields) must be equal. Files already in the current format are left
alone. Needs torch only for version-1 input.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from odin_mj.learning.checkpoint import MAGIC, read_checkpoint, write_checkpoint
from odin_mj.learning.config import NQLConfig
from odin_mj.learning.learner import NeuralQLearner, upgrade_payload


def _is_learner_state(obj: Any) -> bool:
    return isinstance(obj, dict) and {"config", "n_state", "seed", "rng_state", "network"} <= set(
        obj
    )


def _learner_states(obj: Any, where: str = "") -> dict[str, NeuralQLearner]:
    """Every learner in a payload, rebuilt, by its path."""
    if _is_learner_state(obj):
        return {where: NeuralQLearner.from_checkpoint(obj, source=where or "payload")}
    found: dict[str, NeuralQLearner] = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            found.update(_learner_states(v, f"{where}/{k}"))
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            found.update(_learner_states(v, f"{where}/{i}"))
    return found


def _assert_same(a: Any, b: Any, where: str = "") -> None:
    """Equal trees: arrays bitwise (dtype, shape, bytes), other leaves by ==."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        if a.dtype != b.dtype or a.shape != b.shape or a.tobytes() != b.tobytes():
            raise AssertionError(f"{where}: arrays differ")
    elif isinstance(a, dict) and isinstance(b, dict):
        if list(a) != list(b):
            raise AssertionError(f"{where}: keys {list(a)} != {list(b)}")
        for k in a:
            _assert_same(a[k], b[k], f"{where}/{k}")
    elif isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if len(a) != len(b):
            raise AssertionError(f"{where}: lengths {len(a)} != {len(b)}")
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same(x, y, f"{where}/{i}")
    elif a != b or type(a) is not type(b):
        raise AssertionError(f"{where}: {a!r} != {b!r}")


def _without_learners(obj: Any) -> Any:
    """The payload less its learner states, NQLConfig dicts as NQLConfig (old field names)."""
    if _is_learner_state(obj):
        return {k: _without_learners(v) for k, v in obj.items() if k == "metadata"}
    if isinstance(obj, dict):
        return {
            k: NQLConfig.from_dict(v) if k == "config" else _without_learners(v)
            for k, v in obj.items()
        }
    if isinstance(obj, (list, tuple)):
        return [_without_learners(v) for v in obj]
    return obj


def convert(src: Path, dest: Path) -> str:
    """Convert ``src`` into ``dest`` (may be the same file); returns what was done."""
    if src.read_bytes().startswith(MAGIC):
        return "already current"
    old = read_checkpoint(src)
    new = upgrade_payload(old)
    with tempfile.TemporaryDirectory() as tmp:
        trial = Path(tmp) / dest.name
        write_checkpoint(trial, new)
        back = read_checkpoint(trial)
    before, after = _learner_states(old), _learner_states(back)
    if list(before) != list(after):
        raise AssertionError(f"{src}: learners {list(before)} != {list(after)}")
    for where, learner in before.items():
        # checkpoint() holds every piece of state: weights, target, Adam, RNG, count, replay
        full = "replay" in _lookup(old, where)
        _assert_same(learner.checkpoint(full), after[where].checkpoint(full), f"{src}{where}")
    _assert_same(_without_learners(old), _without_learners(back), str(src))
    write_checkpoint(dest, new)
    return f"converted ({len(before)} learners, bitwise equal)"


def _lookup(obj: Any, where: str) -> Any:
    for part in where.split("/")[1:]:
        obj = obj[int(part)] if isinstance(obj, list) else obj[part]
    return obj


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+", type=Path)
    parser.add_argument(
        "--out", type=Path, help="folder for the converted files (default: in place)"
    )
    args = parser.parse_args()
    for src in args.files:
        dest = src if args.out is None else args.out / src.name
        print(f"{src}: {convert(src, dest)}" + ("" if dest == src else f" -> {dest}"))


if __name__ == "__main__":
    main()
