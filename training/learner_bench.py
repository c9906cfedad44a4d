"""The neural Q-learner's costs, against the same learner written with torch (the comparison).

``TorchQLearner`` is ``NeuralQLearner``'s acting and learning written the ordinary torch way:
Q(s, a) a ``torch.nn.Sequential``, the action set evaluated for a batch of states as one module
call on (B, n_actions, n_state + 1) inputs, the loss differentiated by autograd and stepped by
``torch.optim`` (SGD or Adam); the replay database and its sampling are the numpy ones. It
starts from the numpy learner's initial weights. It exists to measure what torch would cost
(``odin_mj.learning.network``'s docstring has the figures and the decision); it is not used for
training. torch is imported only when one is built.

    .venv/bin/python training/learner_cost.py [--n 2000] [--repeats 5] [--warmup 1000]
    .venv/bin/python training/learner_cost.py --training

prints, one thread, microseconds per call for the default training learner (odin-mj train's
default) and the paper's 3-4-2-1 online SGD learner; with ``--training``, learning's cost over
the physics' in ``odin-mj bench``'s training loop, with the numpy and with the torch learners.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from odin_mj.learning.config import NQLConfig
from odin_mj.learning.learner import NeuralQLearner, replayed_update
from odin_mj.learning.replay import ReplayBuffer

__all__ = ["TorchQLearner", "benchmark"]


class TorchQLearner:
    """``NeuralQLearner`` through torch.nn + torch.optim + autograd (every NQLConfig switch but
    unit recycling, the saturation penalty and the mirror-symmetric network).

    Args:
        n_state, config, seed: as for ``NeuralQLearner`` (the same initial weights).
        dtype: "float32" or "float64", the parameters' and the arithmetic's.
    """

    def __init__(
        self,
        n_state: int,
        config: NQLConfig | None = None,
        seed: int = 0,
        dtype: str = "float32",
    ) -> None:
        import torch

        self._torch = torch
        reference = NeuralQLearner(n_state, config, seed)
        cfg = self.config = reference.config
        if cfg.recycle_period or cfg.saturation_penalty or cfg.mirror_symmetric:
            raise ValueError(
                "the torch comparison learner has no recycle_period, saturation_penalty or "
                "mirror_symmetric"
            )
        self.dtype = getattr(torch, dtype)
        layers: list[torch.nn.Module] = []
        fan_in = n_state + 1
        for h in cfg.hidden:
            layers += [torch.nn.Linear(fan_in, h), torch.nn.Sigmoid()]
            fan_in = h
        layers.append(torch.nn.Linear(fan_in, 1))
        with torch.random.fork_rng(devices=[]):  # leave torch's global generator untouched
            self.net = torch.nn.Sequential(*layers).to(self.dtype)
        with torch.no_grad():
            for p, w in zip(self.net.parameters(), reference.weights(), strict=True):
                p.copy_(torch.from_numpy(w))
        has_target = bool(cfg.target_period)
        self.target = copy.deepcopy(self.net).requires_grad_(False) if has_target else None
        params = list(self.net.parameters())
        if cfg.optimizer == "adam":
            adam = dict(lr=cfg.step_size, betas=cfg.adam_betas, eps=1e-8)
            try:  # the fused CPU kernel (torch >= 2.4) is torch's fastest Adam here
                self.opt = torch.optim.Adam(params, fused=True, **adam)
            except (RuntimeError, TypeError, ValueError):
                self.opt = torch.optim.Adam(params, **adam)
        else:
            self.opt = torch.optim.SGD(params, lr=cfg.step_size)
        self.rng = reference.rng  # past the initial weights' draws: the same samples follow
        self.actions = reference.actions
        self._grid = torch.tensor(self.actions, dtype=self.dtype)
        self.input_scale = reference.input_scale
        self.replay = ReplayBuffer(cfg.replay_size, n_state) if cfg.replay_size > 0 else None
        self.n_updates = 0

    def _q_all(self, net: Any, states: Any) -> Any:
        """Q of every action for states (B, n_state) -> (B, n_actions): one module call."""
        b, n = states.shape
        k = len(self._grid)
        x = self._torch.cat(
            [states[:, None, :].expand(b, k, n), self._grid[None, :, None].expand(b, k, 1)], 2
        )
        return net(x)[..., 0]

    def greedy(self, state: Any) -> float:
        torch = self._torch
        with torch.no_grad():
            s = torch.from_numpy(np.asarray(state, dtype=np.float64) * self.input_scale)
            q = self._q_all(self.net, s.to(self.dtype)[None, :])[0]
            return float(self.actions[int(q.argmax())])

    def act(self, state: Any, explore: bool = True) -> float:
        if explore and self.rng.random() < self.config.epsilon:
            return float(self.actions[self.rng.integers(self.config.n_actions)])
        return self.greedy(state)

    def update(self, state: Any, action: float, reward: float, next_state: Any) -> float:
        s = np.asarray(state, dtype=np.float64) * self.input_scale
        s2 = np.asarray(next_state, dtype=np.float64) * self.input_scale
        return replayed_update(self, s, action, reward, s2)

    def learn_batch(self, x: np.ndarray, rewards: Any, next_states: np.ndarray) -> np.ndarray:
        torch, cfg = self._torch, self.config
        x_t = torch.from_numpy(x).to(self.dtype)
        s2_t = torch.from_numpy(next_states).to(self.dtype)
        r_t = torch.as_tensor(rewards, dtype=self.dtype)
        bootstrap = self.target if self.target is not None else self.net
        b = len(x)
        with torch.no_grad():
            if cfg.action_gap:  # next and current states in one batched pass
                q = self._q_all(bootstrap, torch.cat([s2_t, x_t[:, :-1]]))
                q_next, v_now = q[:b], q[b:].max(1).values
            else:
                q_next = self._q_all(bootstrap, s2_t)
            max_next = q_next.max(1).values
            targets = r_t + cfg.gamma * max_next
            q_ref = self.target(x_t)[:, 0] if cfg.action_gap and self.target is not None else None
        q_sa = self.net(x_t)[:, 0]
        if cfg.action_gap:
            q_ref = q_sa.detach() if q_ref is None else q_ref
            targets = targets - cfg.action_gap * (v_now - q_ref)
        td = targets - q_sa
        loss = 0.5 * (td * td).mean()
        if cfg.lr_decay_updates:
            for group in self.opt.param_groups:
                group["lr"] = cfg.step_size / (1.0 + self.n_updates / cfg.lr_decay_updates)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        self.n_updates += 1
        if self.target is not None and self.n_updates % cfg.target_period == 0:
            with torch.no_grad():
                online, target = list(self.net.parameters()), list(self.target.parameters())
                torch._foreach_copy_(target, online)
        return td.detach().to(torch.float64).numpy()

    def weights(self) -> list[np.ndarray]:
        return [p.detach().to(self._torch.float64).numpy().copy() for p in self.net.parameters()]


def benchmark(
    config: NQLConfig | None = None,
    n: int = 2000,
    seed: int = 0,
    warmup: int = 0,
    repeats: int = 1,
    torch_dtype: str = "float32",
) -> dict[str, float]:
    """Microseconds per call, one torch thread: the numpy learner's ``greedy()``, ``act()`` and
    ``update()`` ("greedy_us", "act_us", "update_us") and ``TorchQLearner``'s greedy pass and
    update ("torch_greedy_us", "torch_update_us"), each the best of ``repeats`` blocks of ``n``
    calls (numpy and torch blocks alternate, so machine load drifts hit both), after ``warmup``
    updates of each (a partly filled replay database, as in training)."""
    import torch

    config = NQLConfig.paper() if config is None else config
    rng = np.random.default_rng(seed)
    total = warmup + repeats * n
    states = rng.uniform(-1.0, 1.0, size=(total + 1, config.n_state))
    states *= np.asarray(config.input_range)
    actions = rng.uniform(-1.0, 1.0, size=total)
    rewards = rng.choice([-1.0, 0.0, 1.0], size=total)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # one behavior thread, as training runs (apps/train.py)
    try:
        learners = {
            "": NeuralQLearner(config.n_state, config, seed),
            "torch_": TorchQLearner(config.n_state, config, seed, torch_dtype),
        }
        for learner in learners.values():
            for i in range(warmup):
                learner.update(states[i], actions[i], rewards[i], states[i + 1])
        best: dict[str, float] = {}
        for r in range(repeats):
            block = range(warmup + r * n, warmup + (r + 1) * n)
            for prefix, lr in learners.items():
                calls: dict[str, Callable[[int], Any]] = {
                    "greedy_us": lambda i, lr=lr: lr.greedy(states[i]),
                    "update_us": lambda i, lr=lr: lr.update(
                        states[i], actions[i], rewards[i], states[i + 1]
                    ),
                }
                if not prefix:
                    calls["act_us"] = lambda i, lr=lr: lr.act(states[i])
                for key, fn in calls.items():
                    start = time.perf_counter()
                    for i in block:
                        fn(i)
                    us = (time.perf_counter() - start) / n * 1e6
                    best[prefix + key] = min(best.get(prefix + key, np.inf), us)
    finally:
        torch.set_num_threads(threads)
    return best
