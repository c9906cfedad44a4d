"""Checks of a stored behavior's networks: before they are built, and once they are loaded.

A checkpoint's payload says which networks to build (their config and state inputs) and holds
their weights. Built as the file says, a small file could make the loader allocate gigabytes
(a config of many 4096-unit layers) or feed a network states of another size; loaded as they
are, NaN or huge weights would drive the vehicle. ``check_stored_nets`` refuses the first
before any allocation, ``check_weights`` the second.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from odin_mj.learning.checkpoint import WeightsError
from odin_mj.learning.config import NQLConfig
from odin_mj.learning.learner import NeuralQLearner
from odin_mj.learning.network import MLP

__all__ = [
    "MAX_WEIGHT_MAGNITUDE",
    "array_bytes",
    "check_stored_nets",
    "check_weights",
    "load_net",
]

#: The largest weight magnitude a loaded network may hold (1e6). The shipped networks' largest
#: (their target networks and Adam's moments included) is 24.6; a weight of 1e6 already
#: saturates every sigmoid unit it feeds, so a larger one comes from a corrupted or diverged
#: file, not a policy (1e300 overflows the forward pass to inf and NaN).
MAX_WEIGHT_MAGNITUDE = 1e6


def check_stored_nets(nets: dict[str, tuple[Any, NQLConfig]], payload: dict[str, Any]) -> None:
    """``ValueError`` unless every stored network ``name -> (entry, config it must have)`` of
    ``payload`` is an object whose ``n_state`` and config are those, and the weights those
    configs declare fit in the arrays the payload holds (so that a config cannot make the
    loader allocate more than the file's own size)."""
    if not nets:
        raise ValueError("the file holds no learner (no DOFs)")
    for name, (entry, needed) in nets.items():
        if not isinstance(entry, dict):
            raise ValueError(f"no learner {name!r} in the file")
        if entry.get("n_state") != needed.n_state:
            raise ValueError(
                f"learner {name} takes {entry.get('n_state')!r} state inputs, the behavior's "
                f"config {needed.n_state}"
            )
        stored = entry.get("config")
        if not isinstance(stored, dict) or NQLConfig.from_dict(stored) != needed:
            raise ValueError(f"learner {name}: config differs from the behavior's")
    declared = sum(MLP(cfg.n_state + 1, cfg.hidden).n_params * 8 for _, cfg in nets.values())
    held = array_bytes(payload)
    if declared > held:
        raise ValueError(
            f"its config declares {declared} bytes of network weights, the file holds "
            f"{held} bytes of arrays"
        )


def array_bytes(tree: Any) -> int:
    """The bytes of every numpy array in a payload tree."""
    if isinstance(tree, dict):
        return sum(array_bytes(v) for v in tree.values())
    if isinstance(tree, list):
        return sum(array_bytes(v) for v in tree)
    return tree.nbytes if isinstance(tree, np.ndarray) else 0


def load_net(
    cls: type[NeuralQLearner], entry: dict[str, Any], config: NQLConfig, source: str
) -> NeuralQLearner:
    """``cls.from_checkpoint(entry, config, source)``, its weights then checked
    (``check_weights``); ``WeightsError`` also for what ``from_checkpoint`` leaves to numpy (a
    generator state of the wrong shape raises IndexError there)."""
    try:
        net = cls.from_checkpoint(entry, config, source=source)
    except (IndexError, AttributeError, OverflowError) as exc:
        raise WeightsError(f"{source}: weights do not match the architecture ({exc})") from exc
    check_weights(source, net)
    return net


def check_weights(source: str, net: NeuralQLearner) -> None:
    """``WeightsError`` naming ``source`` for a network (or its target network) holding a
    weight that is not finite or exceeds ``MAX_WEIGHT_MAGNITUDE``."""
    for kind, arrays in (("network", net.params), ("target network", net.target_params or [])):
        for i, w in enumerate(arrays):
            if not np.isfinite(w).all():
                raise WeightsError(f"{source}: {kind} array {i} holds non-finite weights")
            largest = float(np.abs(w).max()) if w.size else 0.0
            if largest > MAX_WEIGHT_MAGNITUDE:
                raise WeightsError(
                    f"{source}: {kind} array {i} holds a weight of magnitude {largest:.3g}, "
                    f"above {MAX_WEIGHT_MAGNITUDE:g}"
                )
