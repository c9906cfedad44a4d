"""The mission's two RL-based behaviors (section IV, Tables I-II): critics, activations, learners.

Each DOF (x, y, z) of each behavior is learnt independently by its own neural Q-learner
(section V: "Each degree of freedom was implemented independently with its inputs/outputs and
rewards"). A behavior turns per-DOF states into a normalised response (Fig. 1) and learns
off-policy from the coordinated action that was actually applied (section III), so it learns
even while another behavior controls the vehicle.

States are plain arrays, one entry per DOF, as the perception layer provides them (body frame:
x forward along the camera axis, y left, z up):

- target following (Table II): error = target position - (5, 0, 0) m in [-3, 3] m and the
  target velocity estimate in [-0.3, 0.3] m/s; state of DOF k is (error[k], velocity[k]).
  With a learner whose ``input_range`` has three entries, the state of DOF k is
  (error[k], velocity[k], own_velocity[k]), the vehicle's own body velocity as the navigation
  measures it: a switch beyond Table II (see ``TargetFollowingBehavior``).
- obstacle avoidance (Table I): centre = gravity centre of the perceived obstacles per axis in
  [-4, 4] m (+4 when nothing is seen along an axis); state of DOF k is (centre[k],).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from odin_mj.behavior.base import Behavior, register_behavior
from odin_mj.behavior.coordination import BehaviorResponse, normalise
from odin_mj.learning.checkpoint import WeightsError, read_checkpoint, write_checkpoint
from odin_mj.learning.config import NQLConfig
from odin_mj.learning.factored import FactoredQLearner, network_config
from odin_mj.learning.learner import NeuralQLearner
from odin_mj.learning.stored import check_stored_nets, load_net
from odin_mj.perception.sonar import DANGER_DISTANCE_M, OBSTACLE_RANGE_M, SAFE_DISTANCE_M

__all__ = [
    "DOF_NAMES",
    "ObstacleAvoidanceBehavior",
    "TargetFollowingBehavior",
    "obstacle_avoidance_activation",
    "obstacle_axis_activations",
    "obstacle_avoidance_reward",
    "obstacle_avoidance_rewards",
    "obstacle_rewards",
    "target_following_activation",
    "target_following_reward",
    "target_following_rewards",
    "target_rewards",
]

DOF_NAMES = ("x", "y", "z")
_BEHAVIOR_FORMAT = 1

# Table II critic thresholds, m.
_TF_FAR = 2.0
_TF_NEAR = 0.5
# Table I critic thresholds, m, and the sonars' 4 m reach ([-4, 4] m codification).
_OA_SAFE = SAFE_DISTANCE_M
_OA_DANGER = DANGER_DISTANCE_M
_SONAR_RANGE = OBSTACLE_RANGE_M


def target_following_reward(error_axis: float) -> float:
    """Table II critic for one DOF: dist = |x_t|; dist > 2 m -> -1, dist > 0.5 m -> 0, else +1.

    The comparisons are strict, as in the table: dist == 2 gives 0 and dist == 0.5 gives +1.
    """
    dist = abs(error_axis)
    if dist > _TF_FAR:
        return -1.0
    if dist > _TF_NEAR:
        return 0.0
    return 1.0


def target_following_rewards(errors: np.ndarray) -> np.ndarray:
    """Vectorised ``target_following_reward`` (any shape)."""
    dist = np.abs(np.asarray(errors, dtype=np.float64))
    return np.where(dist > _TF_FAR, -1.0, np.where(dist > _TF_NEAR, 0.0, 1.0))


def obstacle_avoidance_reward(centre_axis: float) -> float:
    """Table I critic for one DOF: dist = |x_o|; dist > 3.2 m -> +1, dist > 1.6 m -> 0, else -1.

    The comparisons are strict, as in the table: dist == 3.2 gives 0 and dist == 1.6 gives -1.
    """
    dist = abs(centre_axis)
    if dist > _OA_SAFE:
        return 1.0
    if dist > _OA_DANGER:
        return 0.0
    return -1.0


def obstacle_avoidance_rewards(centres: np.ndarray) -> np.ndarray:
    """Vectorised ``obstacle_avoidance_reward`` (any shape)."""
    dist = np.abs(np.asarray(centres, dtype=np.float64))
    return np.where(dist > _OA_SAFE, 1.0, np.where(dist > _OA_DANGER, 0.0, -1.0))


def target_rewards(percept: Any) -> np.ndarray:
    """Table II's critic per DOF on a percept; a lost target is the worst case (-1 on every DOF).

    The paper is silent on the reward while the target is not seen. Its error is codified as 0
    then, which the critic would score +1, so a lost target is scored as dist > 2 m.
    """
    if not percept.target.visible:
        return np.full(3, -1.0)
    return target_following_rewards(percept.target.error)


def obstacle_rewards(percept: Any) -> np.ndarray:
    """Table I's critic per DOF on a percept's obstacle centre."""
    return obstacle_avoidance_rewards(percept.obstacle.centre)


def target_following_activation(visible: bool) -> float:
    """Table II: act = 1 if the target is visible, otherwise 0."""
    return 1.0 if visible else 0.0


def obstacle_avoidance_activation(distance: float, rule: str = "proximity") -> float:
    """Obstacle avoidance activation from an obstacle distance, m (Table I, section IV).

    Table I prints "act = dist/3 (if act > 1, act = 1)", which is 1 far from obstacles and 0 at
    contact, while section IV says "the activation level is proportional to the proximity of
    obstacles. When obstacles are very close, the activation level is 1". The two disagree.

    - ``rule="proximity"`` (default, the text's meaning with the table's 1/3 per metre slope):
      act = (4 - dist) / 3 clipped to [0, 1]; 0 when nothing is within the 4 m sonar range,
      1 within 1 m.
    - ``rule="table"``: the table verbatim, act = min(dist / 3, 1).
    """
    if rule == "proximity":
        return min(max((_SONAR_RANGE - distance) / 3.0, 0.0), 1.0)
    if rule == "table":
        return min(max(distance / 3.0, 0.0), 1.0)
    raise ValueError(f"rule must be 'proximity' or 'table', got {rule!r}")


def obstacle_axis_activations(centre: Any) -> np.ndarray:
    """Obstacle-avoidance activation per body axis (3,) from the per-axis obstacle centre, m:
    Table I's ramp on each axis's distance, clip((4 - |c_k|) / 3, 0, 1) (the ``"proximity"``
    rule of ``obstacle_avoidance_activation``); 0 on an axis that sees nothing (|c_k| = 4 m).
    Not in the paper, which has one activation: the per-axis hybrid node reads these."""
    dist = np.abs(_per_dof(centre, "centre"))
    return np.clip((_SONAR_RANGE - dist) / 3.0, 0.0, 1.0)


class _PerDofBehavior(Behavior):
    """One neural Q-learner per learning DOF (``learners``); the other DOFs are held at 0.

    With ``config.network_per == "behavior"`` the three DOFs share one network instead
    (``network``, a ``FactoredQLearner``: the paper's future work) and ``learners`` is empty.
    """

    #: The behavior's name inside its checkpoint files (kept from the first file format).
    stored_name: str = ""
    n_states: tuple[int, ...] = ()  #: state inputs per DOF the behavior accepts
    preset: str = ""

    def __init__(
        self, config: NQLConfig | None = None, seed: int = 0, dofs: Sequence[int] = (0, 1, 2)
    ) -> None:
        self.config = NQLConfig.paper(self.preset) if config is None else config
        if self.config.n_state not in self.n_states:
            raise ValueError(
                f"{self.name} takes {' or '.join(map(str, self.n_states))} state inputs per "
                f"DOF, config has {self.config.n_state}"
            )
        self.n_state = self.config.n_state
        self.seed = int(seed)
        self.dofs = tuple(sorted({int(d) for d in dofs}))
        if not set(self.dofs) <= {0, 1, 2}:
            raise ValueError(f"dofs must be a subset of (0, 1, 2), got {dofs}")
        self.learners: dict[int, NeuralQLearner] = {}
        #: The behavior's one network (``network_per="behavior"``), else None.
        self.network: FactoredQLearner | None = None
        if self.config.network_per == "behavior":
            if self.dofs != (0, 1, 2):
                raise ValueError(
                    "one network per behavior learns the three DOFs together: dofs must be "
                    f"(0, 1, 2), got {self.dofs}"
                )
            self.network = FactoredQLearner.for_behavior(self.config, _dof_seed(self.seed, 3))
        else:
            self.learners = {
                d: NeuralQLearner(self.n_state, self.config, _dof_seed(self.seed, d))
                for d in self.dofs
            }

    @property
    def recycled_units(self) -> int:
        """Hidden units its networks have recycled so far (``NQLConfig.recycle_period``)."""
        nets = [*self.learners.values(), *([self.network] if self.network is not None else [])]
        return sum(net.n_recycled for net in nets)

    def _actions(self, states: np.ndarray, explore: bool) -> np.ndarray:
        """Each learning DOF's action (3,) for per-DOF states (3, k); held DOFs 0."""
        if self.network is not None:
            return self.network.act_all(states, explore=explore)
        v = np.zeros(3)
        for d, learner in self.learners.items():
            v[d] = learner.act(states[d], explore=explore)
        return v

    def _respond(self, states: np.ndarray, activation: float, explore: bool) -> BehaviorResponse:
        v = self._actions(states, explore)
        return BehaviorResponse(normalise(v), min(max(float(activation), 0.0), 1.0))

    def _learn(
        self,
        prev_states: np.ndarray,
        applied_action: np.ndarray,
        rewards: np.ndarray,
        states: np.ndarray,
    ) -> np.ndarray:
        action = np.asarray(applied_action, dtype=np.float64).reshape(3)
        if self.network is not None:
            # One transition of the behavior, its reward the sum of the DOFs' critics; the
            # network's one TD error is returned for every DOF.
            td = self.network.update_all(prev_states, action, float(np.sum(rewards)), states)
            return np.full(3, td)
        td = np.full(3, np.nan)
        for d, learner in self.learners.items():
            td[d] = learner.update(prev_states[d], float(action[d]), float(rewards[d]), states[d])
        return td

    def save(
        self,
        path: str | os.PathLike[str],
        metadata: dict[str, Any] | None = None,
        include_replay: bool = True,
    ) -> None:
        """All nets of the behavior in one atomic checkpoint file, with ``metadata`` (e.g. the
        reward reached); config and seed are stored with every learner. ``include_replay``
        False leaves the learners' replay databases out (the shipped weights)."""
        payload = {
            "behavior_format": _BEHAVIOR_FORMAT,
            "behavior": self.stored_name,
            "seed": self.seed,
            "dofs": list(self.dofs),
            "config": self.config.to_dict(),
            "learners": {
                DOF_NAMES[d]: lr.checkpoint(include_replay) for d, lr in self.learners.items()
            },
            **(
                {"network": self.network.checkpoint(include_replay)}
                if self.network is not None
                else {}
            ),
            "metadata": dict(metadata or {}),
        }
        write_checkpoint(path, payload)

    @classmethod
    def load(
        cls, path: str | os.PathLike[str], expected_config: NQLConfig | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Read a behavior saved by ``save``: (behavior, metadata). ``WeightsError`` on a
        missing, truncated or corrupt file, a file of another behavior, a config other than
        ``expected_config``, learners that do not fit it (``check_stored_nets``, before any
        network is built) or weights that are not finite or too large (``load_net``)."""
        data = read_checkpoint(path)
        if str(data.get("behavior")) != cls.stored_name:  # a string, not an array
            raise WeightsError(
                f"{path}: holds behavior {data.get('behavior')!r}, not {cls.stored_name!r}"
            )
        try:
            config = NQLConfig.from_dict(data["config"])
            dofs, saved = tuple(map(int, data["dofs"])), data["learners"]
            meta = data.get("metadata", {})
            if not isinstance(saved, dict) or not isinstance(meta, dict):
                raise TypeError("'learners' and 'metadata' must be objects")
            if config.network_per == "behavior":
                check_stored_nets({"network": (data.get("network"), network_config(config))}, data)
            else:
                check_stored_nets(
                    {DOF_NAMES[d]: (saved.get(DOF_NAMES[d]), config) for d in dofs}, data
                )
            behavior = cls(config, int(data["seed"]), dofs)
        except (KeyError, TypeError, ValueError, IndexError, AttributeError, OverflowError) as exc:
            raise WeightsError(f"{path}: invalid behavior checkpoint ({exc})") from exc
        if expected_config is not None and config != expected_config:
            raise WeightsError(f"{path}: config differs from the expected one")
        if behavior.network is not None:
            behavior.network = load_net(
                FactoredQLearner, data["network"], network_config(config), f"{path} [network]"
            )
            return behavior, dict(meta)
        for d in behavior.dofs:
            behavior.learners[d] = load_net(
                NeuralQLearner, saved[DOF_NAMES[d]], config, f"{path} [{DOF_NAMES[d]}]"
            )
        return behavior, dict(meta)


def _dof_seed(seed: int, dof: int) -> int:
    # Independent streams per DOF from one behavior seed.
    return int(np.random.SeedSequence([seed, dof]).generate_state(1)[0])


def _per_dof(values: Any, name: str) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64).reshape(-1)
    if arr.shape != (3,):
        raise ValueError(f"{name} must have 3 entries (x, y, z), got shape {arr.shape}")
    return arr


@register_behavior
class TargetFollowingBehavior(_PerDofBehavior):
    """Target following (Table II): per DOF, state (x_t, v_xt) -> normalised velocity a_x.

    Args:
        config: learner config for every DOF; ``NQLConfig.paper("target_following")`` default.
        seed: behavior seed; each DOF's learner gets its own stream derived from it.
        dofs: the DOFs that learn and act (0 = x, 1 = y, 2 = z); the others are held at 0,
            e.g. ``dofs=(0,)`` to train x alone as in Figs. 9-11.
    """

    name = "target-following"
    stored_name = "target_following"
    weights_file = "target_following.ckpt"
    training_task = "follow"
    #: Trained alone, a target not seen for 10 periods puts ODIN back behind it (the paper is
    #: silent; an episode must not idle once the target is gone).
    #: A fresh start puts the target up to 0.5 m off its desired place along the learning
    #: DOFs (inside Table II's +1 band) and holds still for one period before the first
    #: observation (settle), so each episode starts from the target's motion at its drawn
    #: start time and no two starts are alike.
    training_settings = {"lost_reset_periods": 10, "settle_periods": 1, "start_offset_m": 0.5}
    accepts_own_velocity = True
    #: 2: Table II's (x_t, v_xt). 3: (x_t, v_xt, u_x), adding the vehicle's own velocity along
    #: the DOF (m/s, body frame, from the navigation): with the vehicle lagging its set-point by
    #: about a period, (x_t, v_xt) alone does not say where the vehicle is heading, so the
    #: state is not Markov (training/README.md, the own-velocity rows of the ablation).
    n_states = (2, 3)
    preset = "target_following"

    @property
    def uses_own_velocity(self) -> bool:
        """Whether the learners take the vehicle's own velocity as a third input."""
        return self.n_state == 3

    def _states(self, error: Any, velocity: Any, own_velocity: Any | None) -> np.ndarray:
        cols = [_per_dof(error, "error"), _per_dof(velocity, "velocity")]
        if self.uses_own_velocity:
            if own_velocity is None:
                raise ValueError(
                    f"{self.name} was trained with the vehicle's own velocity as an input; "
                    "pass own_velocity"
                )
            cols.append(_per_dof(own_velocity, "own_velocity"))
        return np.column_stack(cols)

    def respond(self, percept: Any, explore: bool = False) -> BehaviorResponse:
        """``respond_state`` on a percept (its target state and the vehicle's own velocity)."""
        t = percept.target
        return self.respond_state(t.error, t.velocity, t.activation, explore, percept.own_velocity)

    def rewards(self, percept: Any) -> np.ndarray:
        """Table II's critic per DOF on a percept (``target_rewards``)."""
        return target_rewards(percept)

    def learn(self, prev: Any, applied: np.ndarray, new: Any) -> None:
        """Learn from a period in which the target was seen before and after (there is no
        state otherwise, Table II)."""
        if prev.target.visible and new.target.visible:
            self.learn_state(
                prev.target.error,
                prev.target.velocity,
                applied,
                new.target.error,
                new.target.velocity,
                self.rewards(new),
                prev.own_velocity,
                new.own_velocity,
            )

    def respond_state(
        self,
        error: Any,
        velocity: Any,
        activation: float,
        explore: bool = False,
        own_velocity: Any | None = None,
    ) -> BehaviorResponse:
        """Response for target error (3,), m, and velocity estimate (3,), m/s; ``activation``
        is the perception's (Table II: 1 when visible, else 0). ``explore`` gives the
        epsilon-greedy action of each DOF instead of the greedy one. ``own_velocity`` (3,),
        m/s, the vehicle's body velocity: needed by, and only read by, 3-input learners."""
        states = self._states(error, velocity, own_velocity)
        return self._respond(states, activation, explore)

    def learn_state(
        self,
        prev_error: Any,
        prev_velocity: Any,
        applied_action: Any,
        error: Any,
        velocity: Any,
        reward: Any | None = None,
        prev_own_velocity: Any | None = None,
        own_velocity: Any | None = None,
    ) -> np.ndarray:
        """Off-policy update of every learning DOF from the transition of one period.

        ``applied_action`` (3,) is the normalised command actually applied (the coordinator's
        output); ``reward`` (3,) defaults to Table II's critic on the new ``error``. Returns the
        TD error per DOF (NaN for held DOFs). The own velocities (before, after) are needed by
        3-input learners only.
        """
        prev = self._states(prev_error, prev_velocity, prev_own_velocity)
        new_error = _per_dof(error, "error")
        states = self._states(new_error, velocity, own_velocity)
        rewards = target_following_rewards(new_error) if reward is None else _per_dof(reward, "r")
        return self._learn(prev, applied_action, rewards, states)


@register_behavior
class ObstacleAvoidanceBehavior(_PerDofBehavior):
    """Obstacle avoidance (Table I): per DOF, state (x_o,) -> normalised velocity a_x.

    Args:
        config: learner config for every DOF; ``NQLConfig.paper("obstacle_avoidance")`` default.
        seed: behavior seed; each DOF's learner gets its own stream derived from it.
        dofs: the DOFs that learn and act; the others are held at 0.
    """

    name = "obstacle-avoidance"
    stored_name = "obstacle_avoidance"
    weights_file = "obstacle_avoidance.ckpt"
    training_task = "avoid"
    n_states = (1,)
    preset = "obstacle_avoidance"

    def respond(self, percept: Any, explore: bool = False) -> BehaviorResponse:
        """``respond_state`` on a percept's obstacle centre and activation."""
        return self.respond_state(percept.obstacle.centre, percept.obstacle.activation, explore)

    def rewards(self, percept: Any) -> np.ndarray:
        """Table I's critic per DOF on a percept (``obstacle_rewards``)."""
        return obstacle_rewards(percept)

    def learn(self, prev: Any, applied: np.ndarray, new: Any) -> None:
        """Learn from every period (the sonars always give a state)."""
        self.learn_state(prev.obstacle.centre, applied, new.obstacle.centre, self.rewards(new))

    def solo_command(self, response: BehaviorResponse) -> np.ndarray:
        """Trained alone, obstacle avoidance always has the vehicle: its velocity at full
        activation (the graded activation would keep it still far from every face, where it
        must learn too)."""
        return response.velocity

    def respond_state(
        self, centre: Any, activation: float, explore: bool = False
    ) -> BehaviorResponse:
        """Response for the obstacles' gravity centre (3,), m (+4 m where nothing is seen);
        ``activation`` from perception (see ``obstacle_avoidance_activation``).

        A DOF along which nothing is perceived (|centre| >= 4 m, Table I's "no obstacle")
        proposes no motion: every action scores +1 there, so its greedy action is arbitrary,
        and through the coordinator it would push the vehicle for no reason. The paper is
        silent; this is our rule (training explores with the raw policy, ``explore=True``).
        The unseen DOFs are zeroed before the vector is normalised: normalised first, a seen
        DOF was shrunk by the unseen DOFs' arbitrary actions (a wall at y = 2 m and +-1 on x
        and z gave -0.58 instead of -1 on y).

        The response also carries the activation per axis, ``obstacle_axis_activations``
        (``BehaviorResponse.axis_activation``), for the per-axis hybrid node.
        """
        centre = _per_dof(centre, "centre")
        v = self._actions(centre[:, None], explore)
        if not explore:
            v = v * (np.abs(centre) < _SONAR_RANGE)
        return BehaviorResponse(
            normalise(v),
            min(max(float(activation), 0.0), 1.0),
            obstacle_axis_activations(centre),
        )

    def learn_state(
        self,
        prev_centre: Any,
        applied_action: Any,
        centre: Any,
        reward: Any | None = None,
    ) -> np.ndarray:
        """Off-policy update of every learning DOF; ``reward`` (3,) defaults to Table I's critic
        on the new ``centre``. Returns the TD error per DOF (NaN for held DOFs)."""
        new_centre = _per_dof(centre, "centre")
        rewards = (
            obstacle_avoidance_rewards(new_centre) if reward is None else _per_dof(reward, "r")
        )
        return self._learn(
            _per_dof(prev_centre, "centre")[:, None], applied_action, rewards, new_centre[:, None]
        )
