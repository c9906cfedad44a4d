"""The learner's costs against the same learner written with torch (the measurement behind
the numpy network, ``odin_mj.learning.network``'s docstring).

    .venv/bin/python training/learner_cost.py [--n 2000] [--repeats 5] [--warmup 1000]
    .venv/bin/python training/learner_cost.py --training

prints, one thread, microseconds per call for the default training learner and the paper's
3-4-2-1 online SGD learner; with ``--training``, learning's cost over the physics' in
``odin-mj bench``'s training loop, with the numpy and with the torch learners
(``TorchQLearner`` in training/learner_bench.py).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from learner_bench import TorchQLearner, benchmark

import odin_mj  # noqa: F401  (sets MUJOCO_GL before MuJoCo loads)
from odin_mj.learning.config import NQLConfig


def training_cost(iterations: int = 200, repeats: int = 3) -> dict[str, list[float]]:
    """``odin-mj bench``'s training measurement (``bench_training``: learning against physics
    in the training loop) with the numpy learners and with ``TorchQLearner`` in their place,
    float32 and float64, alternately ``repeats`` times: "learning_over_physics" per run."""
    import torch

    from odin_mj.apps import bench
    from odin_mj.apps import train as training

    make = training._new_behavior

    def with_torch(dtype: str) -> Callable[..., Any]:
        def build(*args: Any, **kwargs: Any) -> Any:
            behavior = make(*args, **kwargs)
            for d, lr in list(behavior.learners.items()):
                behavior.learners[d] = TorchQLearner(lr.n_state, lr.config, lr.seed, dtype)
            return behavior

        return build

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    out: dict[str, list[float]] = {}
    try:
        for _ in range(repeats):
            for name, build in (
                ("numpy", make),
                ("torch_float32", with_torch("float32")),
                ("torch_float64", with_torch("float64")),
            ):
                result = bench.bench_training(iterations=iterations, make_behavior=build)
                out.setdefault(name, []).append(result["learning_over_physics"])
    finally:
        torch.set_num_threads(threads)
    return out


def main() -> None:
    import argparse

    from odin_mj.apps import trial

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=2000, help="calls per timed block")
    parser.add_argument("--repeats", type=int, default=5, help="blocks; the best is reported")
    parser.add_argument("--warmup", type=int, default=1000, help="updates before timing")
    parser.add_argument(
        "--training",
        action="store_true",
        help="instead: learning over physics in odin-mj bench's training loop, numpy vs torch",
    )
    args = parser.parse_args()
    if args.training:
        for name, ratios in training_cost().items():
            print(f"{name:14s} learning_over_physics {' '.join(f'{r:.2f}' for r in ratios)}")
        return
    configs = {
        # The default training learner, exactly as `odin-mj train` builds it.
        "default": trial.nql_config(trial.TrainConfig()),
        "paper 3-4-2-1 SGD": NQLConfig.paper(),
    }
    print(f"µs per call, one thread; best of {args.repeats} x {args.n} calls")
    print(f"{'learner':20s} {'call':8s} {'numpy':>8s} {'torch f32':>10s} {'torch f64':>10s}")
    for name, cfg in configs.items():
        runs = {
            dt: benchmark(cfg, args.n, 0, args.warmup, args.repeats, dt)
            for dt in ("float32", "float64")
        }
        for call in ("update", "greedy"):
            print(
                f"{name:20s} {call:8s} {runs['float32'][call + '_us']:8.0f} "
                f"{runs['float32']['torch_' + call + '_us']:10.0f} "
                f"{runs['float64']['torch_' + call + '_us']:10.0f}"
            )


if __name__ == "__main__":
    main()
