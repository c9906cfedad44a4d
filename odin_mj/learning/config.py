"""``NQLConfig``: the neural Q-learner's hyper-parameters, and the one place they are checked.

Every field's type and range is checked when an ``NQLConfig`` is made (``__post_init__``), so a
config built in Python, read from a checkpoint (``from_dict``) or given as JSON on the command
line (``json_fields``, ``NQLConfig.with_overrides``, ``presets.learner_config``) is refused
the same way, with a ``ValueError`` naming the field; a value of the wrong type (a str, a
float where an integer is expected, a bool where a number is) raises
``odin_mj.sim.limits.WrongType``, a ``TypeError`` that is also a ``ValueError``. The sizes
(the network's layers and units, the action levels, the replay database and its minibatches)
have the caps of ``odin_mj.sim.limits``, each refused with its reason.

The fields are what a shipped preset (``presets.LEARNER_PRESETS``), the shipped weights or a
documented result needs. The switches that none of them turns on (``REMOVED_FIELDS``: tanh
units, double Q, a Polyak target, TD clipping, the Expected-SARSA bootstrap, nearest-sample
replacement, q_scale, optimistic or fixed-range initialisation, weight decay, a faster output
bias, slope- and spread-gated recycling) were removed from the core after commit d2114ff, where
they and the ablations that measured them can be rerun. Configs written before (the shipped
weights, older checkpoints and convergence.json files) still read: a removed field at its
default is dropped; at any other value ``from_dict`` refuses it, naming the field.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from odin_mj.sim import limits

__all__ = ["REMOVED_FIELDS", "TABLES", "NQLConfig", "json_fields"]

#: The commit that still has the fields of ``REMOVED_FIELDS`` (and the runs that used them).
REMOVED_AFTER = "d2114ff"

#: Fields removed from the core -> the default a config written before may hold them at (the
#: learner then learnt exactly as it does now). "activation" is hidden_activation's older name.
REMOVED_FIELDS: dict[str, Any] = {
    "activation": "logistic",
    "hidden_activation": "logistic",
    "init_range": None,
    "init_q": 0.0,
    "q_scale": 1.0,
    "replay_replace": "fifo",
    "target_tau": 0.0,
    "double_q": False,
    "td_clip": None,
    "bootstrap": "max",
    "weight_decay": 0.0,
    "output_bias_rate": 1.0,
    "recycle_slope": 0.0,
    "recycle_max_q_spread": 0.0,
}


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
    slope is 42 % of the maximum. ``learner.init_ranges`` turns this into a uniform weight range
    per layer from the fan-in and the input ranges."""

    input_scaling: bool = False
    """Divide each state input by its ``input_range`` so all inputs lie in [-1, 1]. Off in the
    paper (raw metres and m/s: the velocity input is then 10 times smaller than the error)."""

    replay_size: int = 0
    """Size of the database of the most recent learning samples (SONQL). 0: pure online
    learning as in the paper, one update on the newest sample only. A new sample replaces the
    oldest once the database is full."""

    updates_per_step: int = 1
    """Minibatch updates per ``update()`` call when replay is on (a replay ratio). The paper's
    online learner and SONQL as described do 1."""

    replay_priority: float = 0.0
    """Prioritised replay exponent (Schaul et al. 2016): samples are drawn with probability
    proportional to (|TD| + 0.01)^replay_priority (a new sample: the highest stored priority,
    at least 1), without importance weights. Rare informative samples (the few periods with the
    target in view while the database fills with a lost target's) are then replayed far more
    often. 0: uniform sampling."""

    replay_batch: int = 32
    """Samples per update when replay is on: the newest sample plus ``replay_batch - 1`` drawn
    from the database with the learner's generator."""

    target_period: int = 0
    """Copy the online network into a target network every this many updates; the target
    network gives max_a' Q(s', a'). 0: no target network."""

    action_gap: float = 0.0
    """Advantage learning (Baird 1999; Bellemare et al. 2016, "Increasing the action gap"):
    the target becomes r + gamma max_a' Q(s', a') - action_gap * (max_b Q(s, b) - Q(s, a)),
    with Q from the target network when there is one. Any value in [0, 1) keeps the greedy
    policy's fixed point but widens the gap between the best and the other actions, which a
    3-4-2-1 network otherwise loses: here one action moves the vehicle only a few centimetres
    in one period, so the action's share of Q is tiny next to the state's. 0: off."""

    optimizer: str = "sgd"
    """"sgd" (plain backpropagation, the paper) or "adam"."""

    learning_rate: float | None = None
    """Step size of the optimizer. None: alpha (the paper's direct Q-learning)."""

    adam_betas: tuple[float, float] = (0.9, 0.999)
    """Adam's moment decay rates (only with optimizer="adam"); below 1, which would divide by
    zero in Adam's bias correction."""

    lr_decay_updates: int = 0
    """Harmonic step-size decay: the step size after n updates is step_size / (1 + n / this),
    so late learning settles instead of moving a converged policy about (half the step size
    after this many updates). 0: constant step size, as in the paper."""

    saturation_penalty: float = 0.0
    """Coefficient c of a penalty on saturated hidden units, added to the loss of every step:
    c times the mean over the minibatch's rows of the sum over hidden units of
    max(|z| - ``saturation_margin``, 0)^2, z a unit's pre-activation (0: off, as in the
    paper). The paper initialises the weights so that the units work "between the lineal and
    non-lineal zone of the sigmoidal functions"; in Table II's 4-2 network the trials that
    never learn have every first-layer unit far out on a plateau (mean pre-activations of
    -8.5 to +9.3, docs/history.md), where the TD errors' gradients vanish. The penalty pulls a
    unit back while it still has a gradient, smoothly, where ``recycle_period`` renews a unit
    only once it is lost (and zeroes its outgoing weights, which a 2-unit layer feels)."""

    saturation_margin: float = 4.0
    """|z| up to which a unit pays no ``saturation_penalty`` (4: the logistic's slope there is
    7 % of its largest)."""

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
    ``recycle_samples`` newest database samples is below ``recycle_std`` of its largest (1/2)
    gets fresh incoming weights (the initial distribution, from the learner's generator) and
    zero outgoing weights, its mean output moved into the next layer's bias, so the network's
    function is kept to within that deviation. Needs a replay database."""

    recycle_std: float = 0.01
    """Relative output deviation below which ``recycle_period`` recycles a hidden unit."""

    recycle_samples: int = 1000
    """Newest database samples over which ``recycle_period`` measures the units' outputs."""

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
    learnt by backpropagation through both halves. Off in the paper; the preset
    ``sonql-mirror``.

    Why (not in the paper): every DOF's critic scores |error| (Table II) or |x_o| (Table I),
    its state inputs are errors and velocities along that DOF and its action a velocity along
    it, so mirroring the DOF (s -> -s, a -> -a) leaves its task unchanged wherever the
    vehicle's velocity response is symmetric: exact for surge and sway (the horizontal
    thrusters mirror into each other), approximate for heave, where buoyancy and the
    thrusters' weaker reverse are left to the velocity controller. A plain network learns
    each side only from the side's own samples: in the mission, learners that met walls on
    one side only learnt obstacle avoidance one-sided (docs/history.md, "Learnt together").
    The symmetric network learns from the real transitions alone (no mirrored sample is
    stored or replayed); what one side teaches holds for the other by construction, as in
    MDP homomorphic networks (van der Pol et al. 2020). Twice the network rows per update.
    Per-DOF learners only (``network_per`` "dof")."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            plain = _plain(value)
            if plain is not value:  # numpy's numbers, stored as Python's (the config is JSON)
                object.__setattr__(self, f.name, plain)
            _check_field(f.name, plain)
        if self.n_actions % 2 == 0:
            raise ValueError(f"n_actions must be odd (0 in the set), got {self.n_actions}")
        if self.mirror_symmetric and self.network_per != "dof":
            raise ValueError("mirror_symmetric is for the per-DOF learners (network_per 'dof')")
        if self.recycle_period and not self.replay_size:
            raise ValueError("recycle_period needs a replay database (replay_size > 0)")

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
        return dataclasses.replace(cls(**_table(behavior)), **overrides)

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
        return dataclasses.replace(cls(**_table(behavior)), **{**improved, **overrides})

    def with_overrides(self, **values: Any) -> NQLConfig:
        """This config with fields replaced by JSON values (``json_fields``: lists for tuples),
        e.g. ``cfg.with_overrides(hidden=[64, 64], action_gap=0.5)``; ``ValueError`` naming
        an unknown, removed or invalid field."""
        return dataclasses.replace(self, **json_fields(values))

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict (tuples become lists), in field order."""
        return {
            k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> NQLConfig:
        """Inverse of ``to_dict``, also of configs written before fields were removed: a
        removed field (``REMOVED_FIELDS``) at its default is dropped, at another value refused
        (``ValueError`` naming it); any other unknown key is an error too, and ``TypeError`` a
        ``data`` that is not a mapping."""
        if not isinstance(data, Mapping):
            raise TypeError(f"an NQLConfig is read from a mapping, got {type(data).__name__}")
        unknown = sorted(set(data) - set(_FIELD_KINDS) - set(REMOVED_FIELDS))
        if unknown:  # a config of another version, named as such (not as an override)
            raise ValueError(f"unknown NQLConfig fields: {unknown}")
        return cls(**json_fields(data))


def json_fields(values: Mapping[str, Any]) -> dict[str, Any]:
    """NQLConfig field values from JSON ones (a command line's ``--learner-set``, a
    checkpoint's config): lists of the tuple fields as tuples, the names checked. A removed
    field at its default is dropped (it changes nothing); ``ValueError`` for an unknown name or
    a removed field at another value. The values themselves are checked by ``NQLConfig``."""
    unknown = sorted(set(values) - set(_FIELD_KINDS) - set(REMOVED_FIELDS))
    if unknown:
        raise ValueError(
            f"unknown learner overrides {unknown}; NQLConfig fields: {sorted(_FIELD_KINDS)}"
        )
    out: dict[str, Any] = {}
    for name, value in values.items():
        if name in REMOVED_FIELDS:
            if _removed_at_default(name, value):
                continue
            raise ValueError(
                f"NQLConfig field {name}={value!r} was removed from the learning core (only its "
                f"default {REMOVED_FIELDS[name]!r} reads); commit {REMOVED_AFTER} still has it"
            )
        is_tuple = _FIELD_KINDS[name].startswith("tuple[")
        out[name] = tuple(value) if is_tuple and isinstance(value, list) else value
    return out


def _removed_at_default(name: str, value: Any) -> bool:
    """Whether the removed field ``name`` is held at its default (a bool only as a bool)."""
    default = REMOVED_FIELDS[name]
    return isinstance(value, bool) == isinstance(default, bool) and value == default


#: The Table presets: inputs (x_t, v_xt, a_x) -> 4 sigmoid -> 2 sigmoid -> 1 linear (Table II,
#: target following) and (x_o, a_x) -> 5 sigmoid -> 3 sigmoid -> 1 linear (Table I, obstacle
#: avoidance).
TABLES: dict[str, dict[str, Any]] = {
    "target_following": dict(hidden=(4, 2), input_range=(3.0, 0.3)),
    "obstacle_avoidance": dict(hidden=(5, 3), input_range=(4.0,)),
}


def _table(behavior: str) -> dict[str, Any]:
    try:
        return TABLES[behavior]
    except KeyError:
        raise ValueError(
            f"unknown Table preset {behavior!r}; choose from {sorted(TABLES)}"
        ) from None


# -- checking --------------------------------------------------------------------------------
#: Each field's annotation, e.g. "tuple[int, ...]", "float | None".
_FIELD_KINDS = {f.name: str(f.type).replace(" ", "") for f in dataclasses.fields(NQLConfig)}

#: Numeric ranges: field -> (low, high, low allowed, high allowed); for a tuple field, every
#: entry's. The sizes' upper limits are the caps of ``odin_mj.sim.limits`` (``_CAPS``, each
#: with its reason): the replay database and the networks are allocated at once and every
#: update costs in proportion to them, so ``replay_size=1e12`` or a network of 10^5-unit
#: layers must fail here, not in numpy or hours into a run.
_RANGES: dict[str, tuple[float, float, bool, bool]] = {
    "hidden": (1, limits.HIDDEN_UNITS.value, True, True),
    "input_range": (0.0, math.inf, False, False),
    "alpha": (0.0, 10.0, False, True),
    "gamma": (0.0, 1.0, True, False),
    "epsilon": (0.0, 1.0, True, True),
    "n_actions": (3, limits.ACTION_LEVELS.value, True, True),
    "init_preactivation": (0.0, 100.0, False, True),
    "replay_size": (0, limits.REPLAY_SIZE.value, True, True),
    "updates_per_step": (1, limits.UPDATES_PER_STEP.value, True, True),
    "replay_priority": (0.0, math.inf, True, False),
    "replay_batch": (1, limits.REPLAY_BATCH.value, True, True),
    "target_period": (0, 10**9, True, True),
    "action_gap": (0.0, 1.0, True, False),
    "learning_rate": (0.0, 10.0, False, True),
    "adam_betas": (0.0, 0.999999, True, True),
    "lr_decay_updates": (0, math.inf, True, False),
    "saturation_penalty": (0.0, math.inf, True, False),
    "saturation_margin": (0.0, math.inf, True, False),
    "recycle_period": (0, math.inf, True, False),
    "recycle_std": (0.0, 1.0, False, False),
    "recycle_samples": (1, math.inf, True, False),
}

_CHOICES = {"optimizer": ("sgd", "adam"), "network_per": ("dof", "behavior")}

#: The sizes capped in ``odin_mj.sim.limits``: an entry above its cap is refused with the
#: cap's reason.
_CAPS = {
    "hidden": limits.HIDDEN_UNITS,
    "n_actions": limits.ACTION_LEVELS,
    "replay_size": limits.REPLAY_SIZE,
    "updates_per_step": limits.UPDATES_PER_STEP,
    "replay_batch": limits.REPLAY_BATCH,
}


def _check_field(name: str, value: Any) -> None:
    """The type the field's annotation asks for (bool, int, finite number, str, tuple of
    those; None where it allows None), its range and its choices; ``ValueError`` naming it
    (``limits.WrongType`` for a wrong type)."""
    kind = _FIELD_KINDS[name]
    if kind.endswith("|None"):
        if value is None:
            return
        kind = kind.removesuffix("|None")
    if kind.startswith("tuple["):
        parts = kind[len("tuple[") : -1].split(",")
        element = parts[0]
        size = None if parts[-1] == "..." else len(parts)
        if (
            not isinstance(value, tuple)
            or not value
            or (size is not None and len(value) != size)
            or not all(_is_kind(v, element) for v in value)
        ):
            many = "a non-empty tuple of" if size is None else f"a tuple of {size}"
            infinite = isinstance(value, tuple) and bool(value) and _numbers(value, element)
            raise (ValueError if infinite else limits.WrongType)(
                f"{name} must be {many} {element}s (in JSON a list), got {value!r}"
            )
        entries = value
    elif not _is_kind(value, kind):
        what = {"float": "a finite number", "int": "an integer", "bool": "true or false"}
        raise (ValueError if _numbers((value,), kind) else limits.WrongType)(
            f"{name} must be {what.get(kind, 'a ' + kind)}, got {value!r}"
        )
    else:
        entries = (value,)
    if name in _CHOICES and value not in _CHOICES[name]:
        raise ValueError(f"{name} must be one of {_CHOICES[name]}, got {value!r}")
    if name in _RANGES:
        low, high, low_ok, high_ok = _RANGES[name]
        for v in entries:
            if not ((low <= v if low_ok else low < v) and (v <= high if high_ok else v < high)):
                cap = _CAPS.get(name)
                why = f": above {cap.describe()}" if cap is not None and v > high else ""
                raise ValueError(
                    f"{name} must lie in {'[' if low_ok else '('}{low:g}, {high:g}"
                    f"{']' if high_ok else ')'}, got {value!r}{why}"
                )
    if name == "hidden" and len(value) > limits.HIDDEN_LAYERS.value:
        raise ValueError(
            f"hidden must have at most {limits.HIDDEN_LAYERS.value:g} layers, got {len(value)}: "
            f"above {limits.HIDDEN_LAYERS.describe()}"
        )


def _plain(value: Any) -> Any:
    """``value`` with numpy's integer and float scalars (also inside a tuple) as Python's int
    and float: the same numbers, which ``to_dict`` can write as JSON."""
    if isinstance(value, tuple):
        plain = tuple(_plain(v) for v in value)
        return value if all(p is v for p, v in zip(plain, value, strict=True)) else plain
    if isinstance(value, (bool, int, float)):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    return value


def _numbers(values: tuple, kind: str) -> bool:
    """Whether a float field's ``values`` failed only by not being finite (NaN, an infinity:
    a bad value, ``ValueError``) rather than by their type (``WrongType``)."""
    return kind == "float" and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in values
    )


def _is_kind(value: Any, kind: str) -> bool:
    """Whether ``value`` is a JSON-able ``kind``: bool, str, int (not a bool) or float (any
    finite int or float, not a bool)."""
    if kind == "bool":
        return isinstance(value, bool)
    if kind == "str":
        return isinstance(value, str)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    if kind == "int":
        return isinstance(value, int)
    return math.isfinite(value)
