"""Neural Q-learning: a continuous Q-learning behavior learner (section III, Figs. 4-5).

A small feed-forward network approximates Q(s, a): its inputs are the continuous state and one
action, its output the Q value. Sigmoid hidden layers and a linear output, as in Tables I-II.
The greedy action is found by evaluating every action of a finite action set (section III:
"a finite set, which guarantee enough resolution, is used"), and the weights follow direct
Q-learning: one backpropagation step toward r + gamma * max_a' Q(s', a') with learning rate
alpha (Fig. 4 (e)).

This module reads top to bottom: ``NQLConfig`` (the hyper-parameters, the paper's and the
improved presets), ``init_ranges`` (the initial weights), then ``NeuralQLearner`` (acting,
learning, checkpoints). The parts live beside it: ``network`` (the numpy MLP, its
backpropagation, SGD and Adam, and why it is numpy rather than torch, measured), ``replay``
(the SONQL database), ``checkpoint`` (the file format and its specification) and
``training/learner_bench.py`` (the learner's costs against a torch implementation).

Improvements over the paper, each behind an ``NQLConfig`` switch and all off in
``NQLConfig.paper()``: input scaling, a replayed database of learning samples (semi-online
neural Q-learning, SONQL, the authors' later work; oldest-first or nearest-sample replacement,
one or more minibatches per step), a target network (hard copies or Polyak), double Q,
advantage learning (a wider action gap), TD-error clipping, optimistic initial Q, tanh instead
of logistic units, and Adam instead of SGD. training/standin_ablation.py measures them.

Costs: see ``odin_mj.learning.network``'s docstring (measured there against torch) and
training/learner_bench.py.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from odin_mj.learning.checkpoint import WeightsError, copy_into, read_checkpoint, write_checkpoint
from odin_mj.learning.network import MLP, SGD, Adam
from odin_mj.learning.replay import ReplayBuffer

__all__ = [
    "NQLConfig",
    "NeuralQLearner",
    "WeightsError",
    "init_ranges",
    "read_checkpoint",
    "upgrade_payload",
    "write_checkpoint",
]

#: Layout version of ``NeuralQLearner.checkpoint()``'s dict. 1: "network" is a
#: torch.nn.Sequential state_dict ("0.weight", "0.bias", "2.weight", ...), still read; 2:
#: "network" is the list W1, b1, W2, b2, ... of ``weights()``.
STATE_VERSION = 2


@dataclass(frozen=True)
class NQLConfig:
    """Hyper-parameters of one neural Q-learner. Defaults are the paper's (Table II, x DOF).

    ``NQLConfig.paper(behavior)`` gives the Table I or Table II network exactly;
    ``NQLConfig.sonql(behavior)`` the best configuration measured on the 1-D stand-in
    (training/standin_ablation.py, runs/standin_ablation/).
    """

    hidden: tuple[int, ...] = (4, 2)
    """Sigmoid hidden layer sizes. Table II (target following): 4 then 2 neurons; Table I
    (obstacle avoidance): 5 then 3. The output layer is one linear neuron (the Q value)."""

    input_range: tuple[float, ...] = (3.0, 0.3)
    """Half-range of each state input, in its own unit. Table II: x_t in [-3, 3] m and v_xt in
    [-0.3, 0.3] m/s; Table I: x_o in [-4, 4] m. Used for input scaling and to derive the initial
    weight range. The action input's half-range is 1 (normalised velocity)."""

    hidden_activation: str = "logistic"
    """Hidden units' sigmoidal function: "logistic", 1 / (1 + exp(-z)) in (0, 1), or "tanh",
    in (-1, 1). Both are sigmoidal (Tables I-II) and span the same functions
    (logistic(z) = (1 + tanh(z / 2)) / 2), but tanh units are zero-centred, which changes the
    gradient steps. (Not a behavior's activation level, a response's a. Called "activation"
    before; ``from_dict`` still reads that key.)"""

    alpha: float = 0.1
    """Learning rate alpha (Table I-II, Fig. 4 (e)); the backpropagation step size for SGD."""

    gamma: float = 0.9
    """Discount rate gamma (Tables I-II)."""

    epsilon: float = 0.2
    """Random action probability epsilon of the epsilon-greedy policy (Tables I-II, Fig. 4 (c))."""

    n_actions: int = 21
    """Levels of the finite action set, evenly spaced over [-1, 1] (normalised velocity). 21
    levels give a resolution of 0.1, i.e. 1/30 m/s at ODIN's 1/3 m/s maximum (section V: 0.2 m/s
    is 60 % of the maximum). Must be odd so that 0 (stop) is in the set."""

    init_preactivation: float = 2.0
    """Target RMS of every sigmoid's pre-activation at initialisation. Section III: the initial
    weights produce "an activation level between the lineal and non-lineal zone of the sigmoidal
    functions": the sigmoid is nearly linear for |z| < 1 and saturated for |z| > 4; at |z| = 2 its
    slope is 42 % of the maximum. ``init_ranges`` turns this into a uniform weight range per
    layer from the fan-in and the input ranges."""

    init_range: float | None = None
    """Fixed half-range of the uniform initial weights, overriding the derived ranges (None:
    derive them, see ``init_ranges``)."""

    init_q: float = 0.0
    """Added to the output bias at initialisation, so the network starts out predicting about
    this Q everywhere. 0 as in the paper; 1 / (1 - gamma) = 10, the largest return, is
    optimistic initialisation: actions not yet tried keep looking best until tried."""

    q_scale: float = 1.0
    """The unit of the network's output: it learns Q / q_scale (1: Q itself, the paper).

    Q-learning is equivariant to the scale of the rewards (the greedy policy of r / c is that
    of r), so this changes only the steps: with rewards in [-1, 1] and gamma 0.9 the paper's
    network must output up to +-10 from two sigmoid units in (0, 1), so its output weights grow
    to ~10 and every backpropagated step into the hidden layers with them, which drives Table
    II's small layers into saturation (``recycle_period``). With ``q_scale = 1 / (1 - gamma)``
    the output spans [-1, 1], the range its initial weights give. Everything outside the
    network (``q_values``, TD errors, ``init_q``, ``td_clip``) stays in Q's own units. SGD's
    output-layer step in Q's units is unchanged by it, the hidden layers' is divided by
    q_scale^2 (so raise ``alpha`` with it). Measured on the 4-2 network
    (renders/learning/table2-tuning/README.md, round 3): no better than 1, with alpha 0.1, 0.32
    or 1."""

    input_scaling: bool = False
    """Divide each state input by its ``input_range`` so all inputs lie in [-1, 1]. Off in the
    paper (raw metres and m/s: the velocity input is then 10 times smaller than the error)."""

    replay_size: int = 0
    """Size of the database of the most recent learning samples (SONQL). 0: pure online
    learning as in the paper, one update on the newest sample only."""

    updates_per_step: int = 1
    """Minibatch updates per ``update()`` call when replay is on (a replay ratio). The paper's
    online learner and SONQL as described do 1."""

    replay_replace: str = "fifo"
    """How a new sample enters a full database: "fifo" replaces the oldest; "nearest" replaces
    the stored sample closest to it in (scaled state, action) space, so the database keeps
    covering every region visited instead of only the last ``replay_size`` iterations (the
    SONQL idea of keeping a representative database)."""

    replay_priority: float = 0.0
    """Prioritised replay exponent (Schaul et al. 2016): samples are drawn with probability
    proportional to (|TD| + 0.01)^replay_priority (a new sample: the highest stored priority,
    at least 1), without importance weights. Rare
    informative samples (the few periods with the target in view while the database fills with
    a lost target's) are then replayed far more often. 0: uniform sampling."""

    replay_batch: int = 32
    """Samples per update when replay is on: the newest sample plus ``replay_batch - 1`` drawn
    uniformly from the database with the learner's generator."""

    target_period: int = 0
    """Copy the online network into a target network every this many updates; the target
    network gives max_a' Q(s', a'). 0: no hard copies."""

    target_tau: float = 0.0
    """Polyak rate of a target network (target += tau * (online - target) each update). 0: off.
    Exclusive with ``target_period``."""

    double_q: bool = False
    """Double Q-learning: choose a' with the online network, evaluate it with the target
    network. Needs a target network."""

    action_gap: float = 0.0
    """Advantage learning (Baird 1999; Bellemare et al. 2016, "Increasing the action gap"):
    the target becomes r + gamma max_a' Q(s', a') - action_gap * (max_b Q(s, b) - Q(s, a)),
    with Q from the target network when there is one. Any value in [0, 1) keeps the greedy
    policy's fixed point but widens the gap between the best and the other actions, which a
    3-4-2-1 network otherwise loses: here one action moves the vehicle only a few centimetres
    in one period, so the action's share of Q is tiny next to the state's. 0: off."""

    td_clip: float | None = None
    """Clip the TD error to [-td_clip, td_clip] in the gradient (a Huber loss). None: off."""

    optimizer: str = "sgd"
    """"sgd" (plain backpropagation, the paper) or "adam"."""

    learning_rate: float | None = None
    """Step size of the optimizer. None: alpha (the paper's direct Q-learning)."""

    adam_betas: tuple[float, float] = (0.9, 0.999)
    """Adam's moment decay rates (only with optimizer="adam")."""

    bootstrap: str = "max"
    """Value of the next state in the TD target. "max": max_a' Q(s', a'), Q-learning (the
    paper), the value of acting greedily from s' on. "expected": the expectation under the
    epsilon-greedy policy itself, (1 - epsilon) max_a' Q(s', a') + epsilon mean_a' Q(s', a')
    (Expected SARSA, van Seijen et al. 2009): the value of the policy that really runs, so the
    learner counts the random actions still to come, as the accumulated reward of Fig. 11 does.
    Still off-policy in the replayed samples' actions."""

    lr_decay_updates: int = 0
    """Harmonic step-size decay: the step size after n updates is step_size / (1 + n / this),
    so late learning settles instead of moving a converged policy about (half the step size
    after this many updates). 0: constant step size, as in the paper."""

    weight_decay: float = 0.0
    """L2 penalty rate on every weight and bias: each step adds ``weight_decay`` times the
    parameters to the gradient (0: off, as in the paper). It pulls the sigmoid units'
    pre-activations back toward the linear zone that large steps push them out of
    (``recycle_period`` renews the units that are lost already)."""

    saturation_penalty: float = 0.0
    """Coefficient c of a penalty on saturated hidden units, added to the loss of every step:
    c times the mean over the minibatch's rows of the sum over hidden units of
    max(|z| - ``saturation_margin``, 0)^2, z a unit's pre-activation (0: off, as in the
    paper). The paper initialises the weights so that the units work "between the lineal and
    non-lineal zone of the sigmoidal functions"; in Table II's 4-2 network the trials that
    never learn have every first-layer unit far out on a plateau (mean pre-activations of
    -8.5 to +9.3, docs/results.md), where the TD errors' gradients vanish. The penalty pulls a
    unit back while it still has a gradient, smoothly, where ``recycle_period`` renews a unit
    only once it is lost (and zeroes its outgoing weights, which a 2-unit layer feels)."""

    saturation_margin: float = 4.0
    """|z| up to which a unit pays no ``saturation_penalty`` (4: the logistic's slope there is
    7 % of its largest)."""

    output_bias_rate: float = 1.0
    """SGD's step on the output neuron's bias, as a multiple of the step size (1: the same step
    as every other parameter, as in the paper). A TD error of one sign over a whole database
    (the values of a poor early policy falling from ``init_q`` towards its own, Table II's
    -1 rewards bootstrapped over 1 / (1 - gamma) periods) moves the hidden units as much as
    that bias, and pushes Table II's few sigmoid units into saturation; a faster bias takes up
    the common shift of Q, leaving the hidden units the TD errors' differences between states
    and actions. SGD only: Adam's step does not depend on a gradient's scale. Measured on the
    4-2 network with ``sonql-recycle`` (10 times, seed 100, renders/learning/table2-tuning,
    round 4): 4 of 6 trials >= 900 from episode 5, no better than without."""

    recycle_period: int = 0
    """Recycle dormant hidden units every this many updates (0: off, as in the paper).

    A sigmoid unit driven into saturation by large steps outputs a constant and passes no
    gradient: it is lost to learning for good. When Table II's 2-unit second layer goes so, Q
    is constant over the actions and the greedy policy never changes again: the two trials of
    the 4-2 network that never learnt in renders/learning/fig11-table2/ (trials 7 and 12) ended
    with both second-layer units' outputs constant to < 1 % of their range over the newest
    1000 samples. This is the dormant-neuron recycling of Sokar et al. 2023 ("The Dormant
    Neuron Phenomenon in Deep Reinforcement Learning", ReDo), for sigmoid units: every
    ``recycle_period`` updates, a hidden unit whose output's standard deviation over the
    ``recycle_samples`` newest database samples is below ``recycle_std`` of its largest (1/2
    for the logistic, 1 for tanh) gets fresh incoming weights (the initial distribution, from
    the learner's generator) and zero outgoing weights, its mean output moved into the next
    layer's bias, so the network's function is kept to within that deviation. Needs a replay
    database."""

    recycle_std: float = 0.01
    """Relative output deviation below which ``recycle_period`` recycles a hidden unit."""

    recycle_slope: float = 0.0
    """Also recycle a hidden unit whose mean slope over the samples (the activation's derivative,
    relative to its largest: 1/4 for the logistic, 1 for tanh) is below this (0: off). A unit
    far out on its plateau can still vary by a few percent of its range, so ``recycle_std``
    keeps it, yet it passes almost no gradient. The trial of the 4-2 network that stayed below
    0 for 10 episodes in round 4 (renders/learning/table2-tuning/README.md) ended with all four
    first-layer units so (pre-activations -9 to +9, slopes 0.010-0.021, output deviations
    0.015-0.019): its second layer, fed near-constant inputs, went dormant again after each of
    its 65 recycles. In the round's 24 other checkpoints every first-layer unit's slope was
    >= 0.05 and every second-layer unit's >= 0.035, hence 0.025 with ``sonql-recycle`` (on seed
    100: 11 of 13 trials >= 900 from episode 5, none that never learnt, against 10 of 13; on
    seed 0, reported once, 7 of 13 against 10 of 13: not kept in any preset). Recycling such a
    unit keeps the function only to within its small variation."""

    recycle_samples: int = 1000
    """Newest database samples over which ``recycle_period`` measures the units' outputs."""

    recycle_max_q_spread: float = 0.0
    """Recycle only while Q is nearly flat over the action set: its spread (max minus min over
    the actions, in Q's units) averaged over the ``recycle_samples`` newest states is below this
    (0: always, as ReDo). In Table II's 2-unit second layer a unit that barely varies can still
    carry all of Q's dependence on the action, and renewing it zeroes its outgoing weights: the
    late collapses of ``sonql-recycle`` (renders/learning/table2-tuning/README.md, "A collapse,
    episode by episode"). Over the seed-100 checkpoints of rounds 4 and 5 the trial that never
    learnt ends with a spread of 0.004 and every other between 0.38 and 2.1, hence 0.04 (about
    their geometric middle). On seed 100 with ``sonql-recycle``: 3 of the first 4 trials >= 900
    from episode 5, the fourth learning late (round 5): not kept in any preset."""

    network_per: str = "dof"
    """What one network learns. "dof" (the paper, section V: "each degree of freedom was
    implemented independently"): every DOF of a behavior has its own learner with its own
    state, action and reward. "behavior" (the paper's future work, section VI: one RL function
    per behavior): one network for the behavior's three DOFs, Q(s, a_x, a_y, a_z) with the
    state of all three DOFs, trained on the sum of the DOFs' rewards, over a factored action
    set: Q(s, a) = Q(s, x, a_x) + Q(s, y, a_y) + Q(s, z, a_z), one network evaluated with a
    DOF selector input (``odin_mj.learning.factored``, which says why factored and not a joint
    set)."""

    mirror_symmetric: bool = False
    """Build the mirror symmetry of one DOF into the network: Q(s, a) = Q(-s, -a), computed as
    (f(s, a) + f(-s, -a)) / 2 with f the MLP above (the same weights at both inputs), and
    learnt by backpropagation through both halves. Off in the paper and in every shipped
    result.

    Why (not in the paper): every DOF's critic scores |error| (Table II) or |x_o| (Table I),
    its state inputs are errors and velocities along that DOF and its action a velocity along
    it, so mirroring the DOF (s -> -s, a -> -a) leaves its task unchanged wherever the
    vehicle's velocity response is symmetric: exact for surge and sway (the horizontal
    thrusters mirror into each other), approximate for heave, where buoyancy and the
    thrusters' weaker reverse are left to the velocity controller. A plain network learns
    each side only from the side's own samples: in the mission, learners that met walls on
    one side only learnt obstacle avoidance one-sided (docs/results.md, "Learnt together").
    The symmetric network learns from the real transitions alone (no mirrored sample is
    stored or replayed); what one side teaches holds for the other by construction, as in
    MDP homomorphic networks (van der Pol et al. 2020). Twice the network rows per update.
    Per-DOF learners only (``network_per`` "dof")."""

    def __post_init__(self) -> None:
        if not isinstance(self.mirror_symmetric, bool):
            raise ValueError(
                f"mirror_symmetric must be true or false, got {self.mirror_symmetric!r}"
            )
        if self.mirror_symmetric and self.network_per != "dof":
            raise ValueError("mirror_symmetric is for the per-DOF learners (network_per 'dof')")
        if not self.hidden or any(int(h) < 1 for h in self.hidden):
            raise ValueError(
                f"hidden must be a non-empty tuple of positive ints, got {self.hidden}"
            )
        if not self.input_range or any(r <= 0 for r in self.input_range):
            raise ValueError(f"input_range must be positive, got {self.input_range}")
        if self.n_actions < 3 or self.n_actions % 2 == 0:
            raise ValueError(f"n_actions must be odd and >= 3 (0 in the set), got {self.n_actions}")
        if not 0.0 <= self.gamma < 1.0:
            raise ValueError(f"gamma must lie in [0, 1), got {self.gamma}")
        if not 0.0 <= self.epsilon <= 1.0:
            raise ValueError(f"epsilon must lie in [0, 1], got {self.epsilon}")
        if self.hidden_activation not in ("logistic", "tanh"):
            raise ValueError(
                f"hidden_activation must be 'logistic' or 'tanh', got {self.hidden_activation!r}"
            )
        if self.optimizer not in ("sgd", "adam"):
            raise ValueError(f"optimizer must be 'sgd' or 'adam', got {self.optimizer!r}")
        if self.target_period and self.target_tau:
            raise ValueError("target_period and target_tau are exclusive")
        if self.double_q and not (self.target_period or self.target_tau):
            raise ValueError("double_q needs a target network (target_period or target_tau)")
        if not 0.0 <= self.action_gap < 1.0:
            raise ValueError(f"action_gap must lie in [0, 1), got {self.action_gap}")
        if self.replay_size < 0 or self.replay_batch < 1 or self.updates_per_step < 1:
            raise ValueError("need replay_size >= 0, replay_batch >= 1, updates_per_step >= 1")
        if self.bootstrap not in ("max", "expected"):
            raise ValueError(f"bootstrap must be 'max' or 'expected', got {self.bootstrap!r}")
        if self.lr_decay_updates < 0:
            raise ValueError(f"lr_decay_updates must be >= 0, got {self.lr_decay_updates}")
        if not (np.isfinite(self.weight_decay) and self.weight_decay >= 0):
            raise ValueError(f"weight_decay must be >= 0, got {self.weight_decay}")
        if not (np.isfinite(self.saturation_penalty) and self.saturation_penalty >= 0):
            raise ValueError(f"saturation_penalty must be >= 0, got {self.saturation_penalty}")
        if not (np.isfinite(self.saturation_margin) and self.saturation_margin >= 0):
            raise ValueError(f"saturation_margin must be >= 0, got {self.saturation_margin}")
        if not (np.isfinite(self.output_bias_rate) and self.output_bias_rate > 0):
            raise ValueError(f"output_bias_rate must be > 0, got {self.output_bias_rate}")
        if self.output_bias_rate != 1.0 and self.optimizer != "sgd":
            raise ValueError(
                "output_bias_rate is an SGD setting (Adam's step ignores a gradient's scale); "
                f"optimizer is {self.optimizer!r}"
            )
        if not (np.isfinite(self.q_scale) and self.q_scale > 0):
            raise ValueError(f"q_scale must be positive, got {self.q_scale}")
        if self.recycle_period < 0 or self.recycle_samples < 1:
            raise ValueError("need recycle_period >= 0 and recycle_samples >= 1")
        if not 0.0 < self.recycle_std < 1.0:
            raise ValueError(f"recycle_std must lie in (0, 1), got {self.recycle_std}")
        if not 0.0 <= self.recycle_slope < 1.0:
            raise ValueError(f"recycle_slope must lie in [0, 1), got {self.recycle_slope}")
        if self.recycle_slope and not self.recycle_period:
            raise ValueError("recycle_slope needs recycle_period > 0 (it is a recycling test)")
        if self.recycle_max_q_spread < 0 or not np.isfinite(self.recycle_max_q_spread):
            raise ValueError(
                f"recycle_max_q_spread must be finite and >= 0, got {self.recycle_max_q_spread}"
            )
        if self.recycle_max_q_spread and not self.recycle_period:
            raise ValueError("recycle_max_q_spread needs recycle_period > 0 (it gates recycling)")
        if self.recycle_max_q_spread and self.network_per != "dof":
            raise ValueError("recycle_max_q_spread is for the per-DOF learners (network_per 'dof')")
        if self.recycle_period and not self.replay_size:
            raise ValueError("recycle_period needs a replay database (replay_size > 0)")
        if self.replay_priority < 0:
            raise ValueError(f"replay_priority must be >= 0, got {self.replay_priority}")
        if self.network_per not in ("dof", "behavior"):
            raise ValueError(f"network_per must be 'dof' or 'behavior', got {self.network_per!r}")
        if self.replay_replace not in ("fifo", "nearest"):
            raise ValueError(
                f"replay_replace must be 'fifo' or 'nearest', got {self.replay_replace!r}"
            )

    @property
    def n_state(self) -> int:
        """Number of state inputs (one per ``input_range`` entry)."""
        return len(self.input_range)

    @property
    def step_size(self) -> float:
        """The optimizer's step size: ``learning_rate`` or, as in the paper, alpha."""
        return self.alpha if self.learning_rate is None else self.learning_rate

    @classmethod
    def paper(cls, behavior: str = "target_following", **overrides: Any) -> NQLConfig:
        """The paper's learner: Table II ("target_following") or Table I ("obstacle_avoidance")."""
        return dataclasses.replace(cls(**_TABLES[behavior]), **overrides)

    @classmethod
    def sonql(cls, behavior: str = "target_following", **overrides: Any) -> NQLConfig:
        """The improved learner on the paper's small networks: the best measured on the stand-in.

        Input scaling; a SONQL database of 10000 samples (a whole 10-episode trial) replayed
        with priorities (exponent 0.6) in 4 minibatches of 32 per step; a target network copied
        every 100 updates; Adam at 0.003 (runs/standin_ablation/results.md, row
        "db10000-per-x4": 6 of 13 trials >= 900 at episode 10, mean 415; the paper's recipe:
        1 of 13, mean -696). It does not reach the paper's Fig. 11 (most trials >= 900 from
        episode 5): see training/standin_ablation.py. The 4 minibatches make ``update()`` about
        5 times dearer; ``updates_per_step=1`` restores the per-period budget at some cost in
        learning ("db10000-per").
        """
        improved = dict(
            input_scaling=True,
            replay_size=10000,
            replay_batch=32,
            replay_priority=0.6,
            updates_per_step=4,
            target_period=100,
            optimizer="adam",
            learning_rate=0.003,
        )
        return dataclasses.replace(cls(**_TABLES[behavior]), **{**improved, **overrides})

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict (tuples become lists)."""
        return {
            k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> NQLConfig:
        """Inverse of ``to_dict``; unknown keys are an error (a config from another version).

        Reads the key "activation" of configs written before ``hidden_activation`` was named
        so (the shipped weights, older runs' convergence.json)."""
        if "activation" in data:
            if "hidden_activation" in data:
                raise ValueError("config has both 'activation' and 'hidden_activation'")
            data = {("hidden_activation" if k == "activation" else k): v for k, v in data.items()}
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"unknown NQLConfig fields: {sorted(unknown)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})


_TABLES: dict[str, dict[str, Any]] = {
    # Table II: inputs (x_t, v_xt, a_x) -> 4 sigmoid -> 2 sigmoid -> 1 linear.
    "target_following": dict(hidden=(4, 2), input_range=(3.0, 0.3)),
    # Table I: inputs (x_o, a_x) -> 5 sigmoid -> 3 sigmoid -> 1 linear.
    "obstacle_avoidance": dict(hidden=(5, 3), input_range=(4.0,)),
}


def init_ranges(config: NQLConfig) -> list[float]:
    """Half-range r of the uniform initial weights U(-r, r) of each layer, first layer first.

    A pre-activation z = sum_i w_i x_i + b with independent w_i ~ U(-r, r) has
    E[z^2] = r^2 / 3 * (sum_i E[x_i^2] + 1). Inputs are taken as uniform over their ranges
    (E[x^2] = R^2 / 3; R = 1 once scaled, and for the action), hidden outputs as uniform over
    (0, 1) (E[h^2] = 1/3). Solving RMS(z) = ``init_preactivation`` gives r for each sigmoid
    layer (section III: start between the linear and saturated zones); the linear output layer
    gets RMS 1, so the initial Q values are small next to the [-10, 10] range that rewards in
    [-1, 1] with gamma = 0.9 allow.

    Paper Table II, unscaled inputs (3 m, 0.3 m/s, 1): r = 1.66, 2.27, 1.34 for the three
    layers; with input scaling the first becomes 2.45. Tanh units are the logistic compressed
    2:1 in z (tanh(z) = 2 logistic(2 z) - 1), so their zones, and the target RMS, are halved;
    their outputs, uniform over (-1, 1), also have E[h^2] = 1/3.
    """
    if config.init_range is not None:
        return [float(config.init_range)] * (len(config.hidden) + 1)
    state_r = np.ones(config.n_state) if config.input_scaling else np.array(config.input_range)
    second_moments = [float(np.sum(state_r**2) / 3.0 + 1.0 / 3.0)]  # state inputs + action
    second_moments += [h / 3.0 for h in config.hidden]
    logistic = config.hidden_activation == "logistic"
    hidden_rms = config.init_preactivation * (1.0 if logistic else 0.5)
    targets = [hidden_rms] * len(config.hidden) + [1.0]
    return [
        t * float(np.sqrt(3.0 / (m + 1.0))) for t, m in zip(targets, second_moments, strict=True)
    ]


class NeuralQLearner:
    """Q(s, a) approximated by a sigmoid MLP and trained by direct Q-learning (Figs. 4-5).

    Args:
        n_state: number of state inputs (Table II: 2, (x_t, v_xt); Table I: 1, x_o); must equal
            ``len(config.input_range)``.
        config: hyper-parameters; ``NQLConfig.paper()`` by default.
        seed: seeds the initial weights and the learner's own generator (exploration, replay
            sampling). Same seed and same calls give identical weights.
    """

    def __init__(self, n_state: int, config: NQLConfig | None = None, seed: int = 0) -> None:
        config = NQLConfig.paper() if config is None else config
        if n_state != config.n_state:
            raise ValueError(
                f"n_state={n_state} but config.input_range has {config.n_state} entries"
            )
        self.n_state = n_state
        self.config = config
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.actions = np.linspace(-1.0, 1.0, config.n_actions)
        self._action_col = self.actions[:, None].astype(np.float32)
        self._scale = (
            1.0 / np.asarray(config.input_range) if config.input_scaling else np.ones(n_state)
        )
        # The network: its architecture, and all parameters in one flat float64 vector whose
        # layer views (W1, b1, W2, b2, ...) the arithmetic uses, so that an optimiser step is
        # a few whole-vector operations.
        self._net = MLP(n_state + 1, config.hidden, config.hidden_activation)
        self._flat = np.zeros(self._net.n_params)
        self._params = self._net.views(self._flat)
        for w, b, r in zip(
            self._params[0::2], self._params[1::2], init_ranges(config), strict=True
        ):
            w[...] = self.rng.uniform(-r, r, size=w.shape)
            b[...] = self.rng.uniform(-r, r, size=b.shape)
        self._params[-1] += config.init_q / config.q_scale
        self._grad_flat = np.zeros_like(self._flat)
        self._grads = self._net.views(self._grad_flat)
        self._opt: SGD | Adam = (
            Adam(self._net.n_params, config.adam_betas) if config.optimizer == "adam" else SGD()
        )
        self.n_updates = 0
        #: Hidden units recycled so far (``NQLConfig.recycle_period``).
        self.n_recycled = 0
        has_target = bool(config.target_period or config.target_tau)
        self._target_flat = self._flat.copy() if has_target else None
        self._target = self._net.views(self._target_flat) if has_target else None
        self._replay = ReplayBuffer(config.replay_size, n_state) if config.replay_size > 0 else None
        # The float32 tanh forms the batched action-set pass evaluates, rebuilt after a change.
        self._form_online: list[tuple[np.ndarray, np.ndarray]] | None = None
        self._form_target: list[tuple[np.ndarray, np.ndarray]] | None = None

    # -- acting ----------------------------------------------------------------------------
    def q_values(self, state: Any) -> np.ndarray:
        """Q(state, a) for every action of the finite set (one batched pass), shape (n_actions,)."""
        return self._q_all(self._scaled(state)[None, :])[0]

    def q(self, state: Any, action: float) -> float:
        """Q(state, action) for one continuous action in [-1, 1] (float64, the gradient path)."""
        x = np.append(self._scaled(state), np.clip(action, -1.0, 1.0))[None, :]
        return float(self._q_rows(self._params, x)[0]) * self.config.q_scale

    def greedy(self, state: Any) -> float:
        """The action of the finite set that maximises Q(state, a) (Fig. 4 (b))."""
        return float(self.actions[int(np.argmax(self.q_values(state)))])

    def act(self, state: Any, explore: bool = True) -> float:
        """Epsilon-greedy action (Fig. 4 (c)): a uniformly random action of the set with
        probability epsilon when ``explore``, otherwise the greedy one."""
        if explore and self.rng.random() < self.config.epsilon:
            return float(self.actions[self.rng.integers(self.config.n_actions)])
        return self.greedy(state)

    def _scaled(self, state: Any) -> np.ndarray:
        s = np.asarray(state, dtype=np.float64)
        if s.shape[-1] != self.n_state:
            raise ValueError(f"state has {s.shape[-1]} entries, expected {self.n_state}")
        return s * self._scale

    def _q_all(self, states: np.ndarray, target: bool = False) -> np.ndarray:
        """Q of every action of the set for scaled states (B, n_state) -> (B, n_actions), from
        the target network if ``target`` and there is one (float32 inside, see
        ``MLP.q_action_set``)."""
        if target and self._target is not None:
            if self._form_target is None:
                self._form_target = self._net.action_set_form(self._target)
            form = self._form_target
        else:
            if self._form_online is None:
                self._form_online = self._net.action_set_form(self._params)
            form = self._form_online
        q = self._net.q_action_set(form, states, self._action_col)
        if self.config.mirror_symmetric:  # f(-s, -a) for the same actions a, exactly negated
            q += self._net.q_action_set(form, -states, -self._action_col)
            q *= 0.5
        if self.config.q_scale != 1.0:
            q *= self.config.q_scale
        return q

    # -- learning --------------------------------------------------------------------------
    def update(self, state: Any, action: float, reward: float, next_state: Any) -> float:
        """One direct Q-learning step (Fig. 4 (e)) for the transition (s, a, r, s').

        ``action`` is the action actually applied, any value in [-1, 1] (off-policy: in the
        mission the coordinated command is applied, not necessarily this behavior's). The
        network moves Q(s, a) toward r + gamma * max_a' Q(s', a') by one gradient step of size
        alpha (SGD) on 0.5 * TD^2; with replay the step is over a minibatch that includes this
        sample. Returns this sample's TD error before the step.
        """
        return replayed_update(self, self._scaled(state), action, reward, self._scaled(next_state))

    def _learn(
        self, x: np.ndarray, rewards: np.ndarray | float, next_states: np.ndarray
    ) -> np.ndarray:
        """One gradient step on a batch of (scaled state, action) inputs x; returns the TDs."""
        cfg = self.config
        targets = rewards + cfg.gamma * self._next_values(next_states)

        acts = self._net.forward(self._params, self._evaluated_rows(x))
        q_out = acts[-1][:, 0]
        if cfg.mirror_symmetric:  # each sample's rows (s, a) and (-s, -a), averaged
            q_out = 0.5 * (q_out[0::2] + q_out[1::2])
        q_sa = q_out * cfg.q_scale
        if cfg.action_gap:
            states_now = x[:, :-1]
            if self._target is None:
                v_now, q_ref = self._q_all(states_now).max(axis=1), q_sa
            else:  # the gap is measured on the target network, as the bootstrap is
                v_now = np.maximum.reduce(self._q_all(states_now, target=True), axis=1)
                q_ref = self._q_rows(self._target, x) * cfg.q_scale
            targets = targets - cfg.action_gap * (v_now - q_ref)
        if cfg.mirror_symmetric:
            return self._descend(acts, targets - q_sa, rows_per_sample=2, row_weight=0.5)
        return self._descend(acts, targets - q_sa)

    def _q_rows(self, params: list[np.ndarray], x: np.ndarray) -> np.ndarray:
        """The network's output (B,) for input rows x (scaled state, action), float64: f(x),
        or (f(x) + f(-x)) / 2 with ``mirror_symmetric``."""
        q = self._net.output(params, self._evaluated_rows(x))
        return 0.5 * (q[0::2] + q[1::2]) if self.config.mirror_symmetric else q

    def _evaluated_rows(self, x: np.ndarray) -> np.ndarray:
        """Input rows (scaled state, action) -> the rows the network evaluates for them: x,
        or each row followed by its mirror (-s, -a) with ``mirror_symmetric``."""
        return _mirrored_rows(x) if self.config.mirror_symmetric else x

    def _next_values(self, next_states: np.ndarray) -> np.ndarray:
        """The bootstrap value of each scaled next state (B,): max_a' Q(s', a') from the
        target network (double Q: at the online network's argmax; "expected": the
        epsilon-greedy policy's own value)."""
        cfg = self.config
        q_next = self._q_all(next_states, target=True)
        if cfg.double_q:
            best = np.argmax(self._q_all(next_states), axis=1)
            v_next = q_next[np.arange(len(best)), best]
        else:
            v_next = np.maximum.reduce(q_next, axis=1)  # .max(axis=1) without its wrapper
        if cfg.bootstrap == "expected":  # the epsilon-greedy policy's own value
            v_next = (1.0 - cfg.epsilon) * v_next + cfg.epsilon * q_next.mean(axis=1)
        return v_next

    def _descend(  # noqa: ANN202
        self,
        acts: list[np.ndarray],
        td: np.ndarray,
        rows_per_sample: int = 1,
        row_weight: float = 1.0,
    ):
        """One optimiser step on L = mean over samples of 0.5 TD^2 (a Huber loss with
        ``td_clip``) from ``forward``'s activations, each sample's dL/dQ carried by its
        ``rows_per_sample`` consecutive network rows, each row's output weighing
        ``row_weight`` in the sample's Q (1 for a sum, 1/2 for the mirrored mean); then the
        target network. ``td`` is in Q's units, the loss in the network's (``q_scale``).
        Returns td."""
        cfg = self.config
        td_grad = td if cfg.td_clip is None else np.clip(td, -cfg.td_clip, cfg.td_clip)
        scale = -row_weight / (len(td) * cfg.q_scale)
        dloss = np.repeat(td_grad * scale, rows_per_sample)[:, None]
        saturation = None
        if cfg.saturation_penalty:
            saturation = (cfg.saturation_penalty, cfg.saturation_margin)
        self._net.backprop(self._params, acts, dloss, self._grads, saturation)
        self._step()
        self.n_updates += 1
        self._update_target()
        if cfg.recycle_period and self.n_updates % cfg.recycle_period == 0:
            self._recycle()
        return td

    def _recycle_inputs(self) -> np.ndarray:
        """Network input rows of the ``recycle_samples`` newest database samples."""
        rp = self._replay
        idx = rp.newest(self.config.recycle_samples)
        return self._network_rows(rp.states[idx], rp.actions[idx])

    def _network_rows(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Database samples (scaled states, applied actions) -> the network's input rows
        (with ``mirror_symmetric`` the mirrored rows too: the units are measured, and recycled,
        over every row the network evaluates)."""
        return self._evaluated_rows(np.column_stack([states, actions]))

    def _deviation_and_slope(self, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per unit of a hidden layer's outputs `h` (samples x units): the output's standard
        deviation and the activation's mean derivative, each relative to its largest (the
        logistic's range 1 and slope 1/4 over 0.5 and 0.25; tanh's 1 and 1)."""
        if self._net.logistic:
            return h.std(axis=0) / 0.5, (h * (1.0 - h)).mean(axis=0) / 0.25
        return h.std(axis=0), (1.0 - h**2).mean(axis=0)

    def q_spread(self, states: np.ndarray) -> float:
        """Mean over scaled `states` (B, n_state) of Q's spread over the action set (max minus
        min, in Q's units): how much Q depends on the action there."""
        q = self._q_all(states)
        return float((q.max(axis=1) - q.min(axis=1)).mean())

    def unit_statistics(self, samples: int | None = None) -> dict[str, Any]:
        """What recycling tests, over the `samples` (default ``recycle_samples``) newest
        database samples: each hidden layer's units' relative ``deviation`` and ``slope``
        (``_deviation_and_slope``) and Q's ``q_spread`` over the actions at their states."""
        rp = self._replay
        if rp is None or rp.count == 0:
            raise ValueError("no database samples to measure the units over")
        idx = rp.newest(self.config.recycle_samples if samples is None else samples)
        acts = self._net.forward(self._params, self._network_rows(rp.states[idx], rp.actions[idx]))
        stats = [self._deviation_and_slope(h) for h in acts[1 : len(self.config.hidden) + 1]]
        return {
            "deviation": [d for d, _ in stats],
            "slope": [s for _, s in stats],
            "q_spread": self.q_spread(rp.states[idx]),
        }

    def _recycle(self) -> int:
        """Recycle the dormant hidden units (``NQLConfig.recycle_period``); returns how many."""
        cfg = self.config
        if cfg.recycle_max_q_spread:  # Q depends on the action: keep every unit (the docstring)
            rp = self._replay
            if rp.count and self.q_spread(rp.states[rp.newest(cfg.recycle_samples)]) >= (
                cfg.recycle_max_q_spread
            ):
                return 0
        x = self._recycle_inputs()
        if len(x) == 0:
            return 0
        acts = self._net.forward(self._params, x)
        ranges = init_ranges(cfg)
        recycled = 0
        fresh_flat = np.zeros_like(self._flat)  # marks the recycled parameters
        fresh = self._net.views(fresh_flat)
        for layer in range(len(cfg.hidden)):
            h = acts[layer + 1]
            deviation, slope = self._deviation_and_slope(h)
            dormant = deviation < cfg.recycle_std
            if cfg.recycle_slope:
                dormant |= slope < cfg.recycle_slope
            dead = np.flatnonzero(dormant)
            if not len(dead):
                continue
            w_in, b_in = self._params[2 * layer], self._params[2 * layer + 1]
            w_out, b_out = self._params[2 * layer + 2], self._params[2 * layer + 3]
            b_out += w_out[:, dead] @ h[:, dead].mean(axis=0)
            w_out[:, dead] = 0.0
            r = ranges[layer]
            w_in[dead] = self.rng.uniform(-r, r, size=w_in[dead].shape)
            b_in[dead] = self.rng.uniform(-r, r, size=len(dead))
            fresh[2 * layer][dead] = fresh[2 * layer + 1][dead] = 1.0
            fresh[2 * layer + 2][:, dead] = 1.0
            recycled += len(dead)
        if recycled:
            self._form_online = None
            self.n_recycled += recycled
            if isinstance(self._opt, Adam):  # the recycled units start with fresh moments
                mask = fresh_flat > 0
                self._opt.m[mask] = 0.0
                self._opt.v[mask] = 0.0
        return recycled

    def _step(self) -> None:
        lr = self.config.step_size
        if self.config.lr_decay_updates:
            lr /= 1.0 + self.n_updates / self.config.lr_decay_updates
        if self.config.weight_decay:
            self._grad_flat += self.config.weight_decay * self._flat
        if self.config.output_bias_rate != 1.0:
            self._grads[-1] *= self.config.output_bias_rate
        self._opt.step(self._flat, self._grad_flat, lr)
        self._form_online = None

    def _update_target(self) -> None:
        if self._target_flat is None:
            return
        cfg = self.config
        if cfg.target_tau:
            self._target_flat += cfg.target_tau * (self._flat - self._target_flat)
            self._form_target = None
        elif self.n_updates % cfg.target_period == 0:
            self._target_flat[...] = self._flat
            self._form_target = None

    # -- checkpoints -----------------------------------------------------------------------
    def weights(self) -> list[np.ndarray]:
        """Copies of the weights and biases, layer by layer (W1, b1, W2, b2, ...)."""
        return [p.copy() for p in self._params]

    def checkpoint(self, include_replay: bool = True) -> dict[str, Any]:
        """Everything needed to resume exactly: weights, config, seed, RNG, optimizer, replay
        (numpy arrays and JSON-able values, copies; ``checkpoint.write_checkpoint`` stores it).

        ``include_replay=False`` leaves the replay database out (shipped weights: the database
        is most of the file and acting needs none of it); such a learner, loaded, starts
        with an empty database."""
        data: dict[str, Any] = {
            "format_version": STATE_VERSION,
            "n_state": self.n_state,
            "config": self.config.to_dict(),
            "seed": self.seed,
            "rng_state": self.rng.bit_generator.state,
            "n_updates": self.n_updates,
            "n_recycled": self.n_recycled,
            "network": self.weights(),
        }
        if self._target_flat is not None:
            data["target"] = self._target_flat.copy()
        if isinstance(self._opt, Adam):
            data["adam"] = {"t": self._opt.t, "m": self._opt.m.copy(), "v": self._opt.v.copy()}
        if self._replay is not None and include_replay:
            data["replay"] = self._replay.state_dict()
        return data

    @classmethod
    def from_checkpoint(
        cls,
        data: dict[str, Any],
        expected_config: NQLConfig | None = None,
        source: str = "checkpoint",
    ) -> NeuralQLearner:
        """Rebuild a learner from ``checkpoint()``; ``WeightsError`` if it does not fit."""
        try:
            config = NQLConfig.from_dict(data["config"])
            learner = cls(int(data["n_state"]), config, int(data["seed"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise WeightsError(f"{source}: invalid learner config ({exc})") from exc
        if expected_config is not None and config != expected_config:
            diff = {
                k: (v, getattr(expected_config, k))
                for k, v in dataclasses.asdict(config).items()
                if v != getattr(expected_config, k)
            }
            raise WeightsError(f"{source}: config differs from the expected one: {diff}")
        try:
            saved = _network_params(data["network"])
            if len(saved) != len(learner._params):
                raise ValueError(f"{len(saved)} weight arrays, expected {len(learner._params)}")
            for dest, src in zip(learner._params, saved, strict=True):
                copy_into(dest, src)  # in place: the flat vector's views stay shared
            learner.rng.bit_generator.state = data["rng_state"]
            learner.n_updates = int(data["n_updates"])
            learner.n_recycled = int(data.get("n_recycled", 0))
            if learner._target_flat is not None:
                copy_into(learner._target_flat, data["target"])
            if isinstance(learner._opt, Adam):
                learner._opt.t = int(data["adam"]["t"])
                copy_into(learner._opt.m, data["adam"]["m"])
                copy_into(learner._opt.v, data["adam"]["v"])
            if learner._replay is not None and "replay" in data:
                learner._replay.load_state_dict(data["replay"])
        except (KeyError, RuntimeError, ValueError, TypeError) as exc:
            raise WeightsError(f"{source}: weights do not match the architecture ({exc})") from exc
        return learner

    def save(self, path: str | os.PathLike[str], metadata: dict[str, Any] | None = None) -> None:
        """Write an atomic checkpoint with the learner's full state and ``metadata``."""
        write_checkpoint(path, {**self.checkpoint(), "metadata": dict(metadata or {})})

    @classmethod
    def load(
        cls, path: str | os.PathLike[str], expected_config: NQLConfig | None = None
    ) -> tuple[NeuralQLearner, dict[str, Any]]:
        """Read a checkpoint written by ``save``: (learner, metadata).

        Raises ``WeightsError`` naming the file on a missing, truncated or corrupt file, or one
        whose architecture or config differs from ``expected_config``.
        """
        data = read_checkpoint(path)
        learner = cls.from_checkpoint(data, expected_config, source=str(path))
        return learner, dict(data.get("metadata", {}))


def _mirrored_rows(x: np.ndarray) -> np.ndarray:
    """Network input rows (B, n) -> (2B, n): each row followed by its negation (the mirrored
    state and action, ``NQLConfig.mirror_symmetric``)."""
    rows = np.empty((2 * len(x), x.shape[1]))
    rows[0::2] = x
    np.negative(x, out=rows[1::2])
    return rows


def replayed_update(
    learner: Any, s: np.ndarray, action: Any, reward: float, s2: np.ndarray
) -> float:
    """The update schedule of ``NeuralQLearner.update`` on scaled states ``s``, ``s2``: online
    (one step on this sample) without a replay database, else the sample pushed and
    ``updates_per_step`` minibatches learnt. Any learner with ``config``, ``rng``, ``_replay``
    and ``_learn(x, rewards, next_states) -> TDs`` shares it (the torch comparison learner of
    ``learner_bench`` does). Returns this sample's TD error before the step."""
    cfg = learner.config
    if np.ndim(action) == 0:
        a = min(max(float(action), -1.0), 1.0)
    else:  # one action per DOF (a factored learner, odin_mj.learning.factored)
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    if learner._replay is None:
        return float(learner._learn(np.append(s, a)[None, :], float(reward), s2[None, :])[0])
    rep = learner._replay
    newest = rep.push(s, a, float(reward), s2, cfg.replay_replace == "nearest")
    td = 0.0
    for k in range(cfg.updates_per_step):
        # The first minibatch always holds the newest sample, so every transition is learnt
        # at least once even before the database has filled.
        n_random = cfg.replay_batch - 1 if k == 0 else cfg.replay_batch
        idx = rep.sample(learner.rng, n_random, prioritised=bool(cfg.replay_priority))
        if k == 0:
            idx = np.append(newest, idx)
        x = np.column_stack([rep.states[idx], rep.actions[idx]])
        td_k = learner._learn(x, rep.rewards[idx], rep.next_states[idx])
        if cfg.replay_priority:
            rep.reprioritise(idx, td_k, cfg.replay_priority)
        if k == 0:
            td = float(td_k[0])
    return td


def _network_params(saved: Any) -> list[Any]:
    """The saved weights as the list W1, b1, W2, b2, ... (state layout 2), also from layout 1's
    torch.nn.Sequential state_dict, whose Linear layers sit at every other module index."""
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


def upgrade_payload(payload: Any) -> Any:
    """``payload`` with every learner state in it (a dict with "config", "n_state", "seed",
    "rng_state" and "network") rewritten in the current layout (``STATE_VERSION``) by loading
    it and taking its ``checkpoint()`` again, and every other "config" entry that is an
    ``NQLConfig`` dict rewritten with the current field names; other entries are kept as they
    are. Used to convert version-1 checkpoint files (training/convert_checkpoint.py)."""
    if isinstance(payload, dict):
        if {"config", "n_state", "seed", "rng_state", "network"} <= set(payload):
            learner = NeuralQLearner.from_checkpoint(payload)
            fresh = learner.checkpoint(include_replay="replay" in payload)
            rest = {k: upgrade_payload(v) for k, v in payload.items() if k not in fresh}
            return {**fresh, **rest}
        out = {}
        for k, v in payload.items():
            out[k] = upgrade_payload(v)
            if k == "config" and isinstance(v, dict):
                try:  # a behavior's config, stored beside its learners'
                    out[k] = NQLConfig.from_dict(v).to_dict()
                except (TypeError, ValueError):
                    pass
        return out
    if isinstance(payload, (list, tuple)):
        return [upgrade_payload(v) for v in payload]
    return payload

