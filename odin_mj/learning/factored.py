"""One network per behavior: the paper's future work (section VI), over a factored action set.

The paper learns each DOF of a behavior with its own network (section V) and names, as future
work, "one RL function" per behavior. ``FactoredQLearner`` is that function for a behavior of
three DOFs (x, y, z): one network, one set of weights, one scalar reward (the sum of the DOFs'
critics, Tables I-II), with the state of all three DOFs as its input:

    Q(s, a_x, a_y, a_z) = Q(s, x, a_x) + Q(s, y, a_y) + Q(s, z, a_z),

where Q(s, d, a) is the network evaluated on the whole state s, a one-hot selector of DOF d and
one action a of the finite set. Every DOF sees every DOF's state, so the network can learn
couplings that separate learners cannot (the y error while x closes in); the reward is the
behavior's, not a DOF's, so it also has to learn which DOF earned it.

Why factored and not a joint action set: a joint set of the per-DOF resolution has
21^3 = 9261 actions, and every learning step would evaluate max_a' Q(s', a') over all of them
for each replayed sample (32 x 9261 network rows per minibatch, ~300 times the per-DOF cost);
a coarse joint set (7^3 = 343) would lose the 1/30 m/s resolution that Table II's learner has.
With the additive form the joint maximum is exact and cheap, the sum of the three per-DOF
maxima (3 x 21 rows per state), and the greedy action is the per-DOF argmax: the cost of the
three per-DOF learners, on one network. The price: Q cannot express an interaction between the
actions of two DOFs (only between the state and each action), which the critics, each a
function of one DOF's error, do not ask for. (Additive action decompositions: Sharma et al.
2017, "Learning to factor policies and action-value functions"; Tavakoli et al. 2018, action
branching.)

Everything else is the ``NeuralQLearner``'s, from the same ``NQLConfig`` (``network_per=
"behavior"``): the optimiser, the replayed database (one sample holds the three applied actions
and the summed reward), the target network, advantage learning, epsilon-greedy exploration
(each DOF explores on its own with probability epsilon, as the per-DOF learners do, so that
both see the same amount of exploration) and the checkpoint format. It is built from the
learner's public parts only (``net``, ``params``, ``target_params``, ``replay``, ``q_all``,
``next_values``, ``descend``, ``network_rows`` and ``replayed_update``), as a learner of one's
own would be.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from odin_mj.learning.config import NQLConfig
from odin_mj.learning.learner import NeuralQLearner, replayed_update
from odin_mj.learning.replay import ReplayBuffer

__all__ = ["N_DOFS", "FactoredQLearner", "network_config"]

#: The DOFs one behavior network learns: x, y, z.
N_DOFS = 3


def network_config(config: NQLConfig) -> NQLConfig:
    """The network's own config from a behavior's per-DOF one: the state inputs are every
    DOF's (the per-DOF ``input_range`` once per DOF) and the DOF selector (3 inputs in [0, 1])."""
    return dataclasses.replace(
        config, input_range=tuple(config.input_range) * N_DOFS + (1.0,) * N_DOFS
    )


class FactoredQLearner(NeuralQLearner):
    """One Q network for three DOFs (see the module docstring).

    Args:
        n_state: the network's state inputs, ``3 * (k + 1)`` for k state inputs per DOF (every
            DOF's state and the DOF selector); ``for_behavior`` derives it.
        config: the network's config (``network_config`` of the behavior's).
        seed: as ``NeuralQLearner``'s.
    """

    def __init__(self, n_state: int, config: NQLConfig | None = None, seed: int = 0) -> None:
        super().__init__(n_state, config, seed)
        if n_state % N_DOFS or n_state // N_DOFS < 2:
            raise ValueError(
                f"a behavior network takes {N_DOFS} x (state inputs per DOF + 1) inputs, "
                f"got {n_state}"
            )
        self.n_state_dof = n_state // N_DOFS - 1
        self.n_full = N_DOFS * self.n_state_dof
        self._selector = np.eye(N_DOFS)
        if self.config.replay_size > 0:  # one sample: every DOF's state, the three actions
            self.replay = ReplayBuffer(self.config.replay_size, self.n_full, N_DOFS)

    @classmethod
    def for_behavior(cls, config: NQLConfig, seed: int) -> FactoredQLearner:
        """The network of a behavior whose per-DOF learner config is ``config``."""
        return cls(N_DOFS * (config.n_state + 1), network_config(config), seed)

    # -- acting ----------------------------------------------------------------------------
    def _scaled_full(self, states: Any) -> np.ndarray:
        s = np.asarray(states, dtype=np.float64).reshape(-1)
        if s.shape != (self.n_full,):
            raise ValueError(
                f"states must hold {N_DOFS} x {self.n_state_dof} values (per DOF), "
                f"got {np.shape(states)}"
            )
        return s * self.input_scale[: self.n_full]

    def _rows(self, full: np.ndarray) -> np.ndarray:
        """Scaled states (B, n_full) -> the network's rows (B * 3, n_full + 3): each state once
        per DOF selector, row b * 3 + d for DOF d."""
        rows = np.empty((len(full), N_DOFS, self.n_full + N_DOFS))
        rows[:, :, : self.n_full] = full[:, None, :]
        rows[:, :, self.n_full :] = self._selector
        return rows.reshape(len(full) * N_DOFS, -1)

    def dof_q_values(self, states: Any) -> np.ndarray:
        """Q(s, d, a) for every DOF d and action a of the set, (3, n_actions); ``states`` is
        every DOF's state, (3, k) or flat."""
        return self.q_all(self._rows(self._scaled_full(states)[None, :]))

    def greedy_all(self, states: Any) -> np.ndarray:
        """The greedy joint action (3,): the per-DOF argmax, exact for the additive Q."""
        return self.actions[np.argmax(self.dof_q_values(states), axis=1)]

    def act_all(self, states: Any, explore: bool = True) -> np.ndarray:
        """Epsilon-greedy joint action (3,): each DOF's action is random with probability
        epsilon (on its own) when ``explore``, otherwise the greedy one."""
        a = self.greedy_all(states)
        if explore:
            for d in range(N_DOFS):
                if self.rng.random() < self.config.epsilon:
                    a[d] = self.actions[self.rng.integers(self.config.n_actions)]
        return a

    # -- learning --------------------------------------------------------------------------
    def update_all(self, states: Any, actions: Any, reward: float, next_states: Any) -> float:
        """One learning step (the ``NeuralQLearner.update`` schedule) for the behavior's
        transition: every DOF's state before and after, the three applied actions and the
        behavior's reward (the sum of its DOFs' critics). Returns the TD error before it."""
        a = np.asarray(actions, dtype=np.float64).reshape(-1)
        if a.shape != (N_DOFS,):
            raise ValueError(f"actions must be {N_DOFS} values, got {np.shape(actions)}")
        return replayed_update(
            self, self._scaled_full(states), a, float(reward), self._scaled_full(next_states)
        )

    def network_rows(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """One row per sample and DOF: the full state, that DOF's selector and its action."""
        return np.column_stack([self._rows(states), actions.reshape(-1)])

    def learn_batch(
        self, x: np.ndarray, rewards: np.ndarray | float, next_states: np.ndarray
    ) -> np.ndarray:
        """One gradient step on a batch x = (scaled full state, 3 actions) of summed Q."""
        cfg = self.config
        n, full, applied = len(x), x[:, : self.n_full], x[:, self.n_full :]
        v_next = self.next_values(self._rows(next_states))  # per DOF: sum for the joint max
        targets = rewards + cfg.gamma * v_next.reshape(n, N_DOFS).sum(axis=1)

        rows = self._rows(full)
        inputs = np.column_stack([rows, applied.reshape(-1)])
        acts = self.net.forward(self.params, inputs)
        q_sa = acts[-1][:, 0].reshape(n, N_DOFS).sum(axis=1)
        if cfg.action_gap:
            if self.target_params is None:
                v_now, q_ref = self.q_all(rows).max(axis=1), q_sa
            else:
                v_now = self.q_all(rows, target=True).max(axis=1)
                q_ref = self.net.output(self.target_params, inputs).reshape(n, N_DOFS).sum(axis=1)
            targets = targets - cfg.action_gap * (v_now.reshape(n, N_DOFS).sum(axis=1) - q_ref)
        return self.descend(acts, targets - q_sa, rows_per_sample=N_DOFS)
