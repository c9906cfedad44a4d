"""Target re-acquisition: a designed third behavior that looks for a lost target (not in the paper).

The paper's mission has two behaviors; when the target leaves the camera's view, target
following's activation drops to 0 (Table II) and nothing looks for it: ODIN waits, held only by
obstacle avoidance. This behavior sits below both in the priority list (Fig. 3's chain) and is
active (a = 1) only while the target is unseen, for at least ``min_unseen_periods`` periods:

1. Predict. For ``predict_s`` after the last sighting, steer toward where the target should be
   now: its last seen position, moved on by its last velocity estimate (Table II's
   "target velocity estim."), held 5 m ahead as target following holds it.
2. Search. Then, with no better guess, sweep that place in an expanding square spiral across
   the camera's view plane (sideways and vertically: ODIN's yaw is held by the low-level
   controller, so it cannot turn to look) while backing off along x, which widens the patch the
   camera sees at the target's distance.

Positions are kept in a frame with the body's axes and the origin where ODIN was at the last
sighting; ODIN's own displacement is dead-reckoned from its navigated body velocity
(``percept.own_velocity``). Both are valid because the heading is held (yaw fixed: the body's
axes do not turn in the world).

Why designed and not learnt: the behavior is active only while the target is unseen, and then
the critic has nothing to measure. Table II's reward needs the target's position; unseen it is
the constant worst case (-1 on every DOF, ``TargetFollowingBehavior.rewards``) whatever the
action, so a Q-learner sees no difference between actions until the target happens to come
back, a sparse, delayed signal the paper's one-step neural Q-learning (section III) does not
propagate. A prediction and a sweep need no learning, and their failure modes are plain.

It keeps its memory (the last seen target state) inside itself: it sees every percept through
``respond`` (the agent calls every behavior each period). ``load_agent`` builds it without
weights (``learnt = False``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from odin_mj.behavior.base import Behavior, register_behavior
from odin_mj.behavior.behaviors import target_following_rewards
from odin_mj.behavior.coordination import BehaviorResponse, normalise
from odin_mj.perception.camera import DESIRED_TARGET_POSITION_BODY
from odin_mj.sim.params import BEHAVIOR_PERIOD_S, MAX_SPEED

__all__ = ["ReacquireConfig", "TargetReacquireBehavior", "spiral_offset"]


@dataclass(frozen=True)
class ReacquireConfig:
    """The re-acquisition's settings (designed, not from the paper unless said)."""

    period_s: float = BEHAVIOR_PERIOD_S  #: behavior period, s (section V: sample time 1 s)
    #: Periods without a detection before the behavior takes over (1: the first unseen one).
    min_unseen_periods: int = 1
    #: How long the last velocity estimate is extrapolated, s; after it the target is assumed
    #: to have stopped (paths dwell; a 0.2 m/s target moves 2 m in 10 s, within the view).
    predict_s: float = 10.0
    #: Position gain: commanded speed (m/s) per metre between ODIN and where it should be.
    gain_per_s: float = 0.15
    #: Fastest command, a fraction of ODIN's maximum velocity (|v| <= 1, Fig. 1).
    max_command: float = 0.9
    #: Square spiral of the search: leg growth per half turn, m, and its sweep speed, m/s.
    search_step_m: float = 1.5
    search_speed_mps: float = 0.2  #: 60 % of ODIN's maximum, the paper's top target speed
    #: Half-extent of the sweep: sideways (body y) and vertically (body z), m; the camera sees
    #: about +-3.8 m x +-2.9 m at 5 m (front_camera: fovy 60 deg, 4:3), the pool is 8 m deep.
    search_half_extent_m: tuple[float, float] = (6.0, 3.0)
    #: The search backs off this far along body x (m), over ``backoff_s`` seconds.
    backoff_m: float = 2.5
    backoff_s: float = 15.0

    def __post_init__(self) -> None:
        if not self.period_s > 0:
            raise ValueError(f"period_s must be positive, got {self.period_s}")
        if self.min_unseen_periods < 1:
            raise ValueError(f"min_unseen_periods must be >= 1, got {self.min_unseen_periods}")
        if not 0 < self.max_command <= 1:
            raise ValueError(f"max_command must be in (0, 1], got {self.max_command}")
        if self.search_step_m <= 0 or min(self.search_half_extent_m) <= 0:
            raise ValueError("search_step_m and search_half_extent_m must be positive")


def spiral_offset(
    distance_m: float,
    step_m: float,
    half_extent_m: tuple[float, float],
    first: tuple[float, float] = (1.0, 1.0),
) -> np.ndarray:
    """The point (y, z), m, a distance ``distance_m`` along an expanding square spiral.

    From (0, 0) the legs run sideways, up, back, down, ..., their lengths growing by ``step_m``
    every second leg (1, 1, 2, 2, 3, 3, ... steps), clipped to +-``half_extent_m``; once a leg
    would lie wholly outside the extent the spiral starts again from the centre. ``first``
    gives the signs of the first sideways and vertical legs (toward where the target went).
    """
    sy, sz = (1.0 if f >= 0 else -1.0 for f in first)
    directions = ((sy, 0.0), (0.0, sz), (-sy, 0.0), (0.0, -sz))
    limit = np.asarray(half_extent_m, dtype=float)
    # One pass of the spiral: enough legs to pass the larger extent on both sides.
    n_legs = 2 * (int(np.ceil(2 * limit.max() / step_m)) + 1)
    lengths = step_m * (np.arange(n_legs) // 2 + 1)
    loop = float(lengths.sum())
    s = float(distance_m) % loop if loop > 0 else 0.0
    point = np.zeros(2)
    for i, length in enumerate(lengths):
        d = np.array(directions[i % 4])
        if s <= length:
            point = point + d * s
            break
        point = point + d * length
        s -= length
    return np.clip(point, -limit, limit)


@register_behavior
class TargetReacquireBehavior(Behavior):
    """Look for a lost target: predict, then sweep (module docstring). Designed, not learnt.

    Args:
        config: the settings (``ReacquireConfig``'s defaults).
        velocity_input: what the perception's target velocity estimate is ("water": through
            the water, the default; "relative": relative to ODIN, ``PerceptionConfig``).
    """

    name = "reacquire-target"
    #: Not learnt: ``load_agent`` constructs it directly (no weights file).
    learnt: ClassVar[bool] = False

    def __init__(
        self, config: ReacquireConfig | None = None, velocity_input: str = "water"
    ) -> None:
        self.config = config or ReacquireConfig()
        self.velocity_input = velocity_input
        self.reset()

    def reset(self) -> None:
        """Forget the target (a new mission)."""
        #: Target at the last sighting, m, in the sighting frame (body axes, origin = ODIN then).
        self.last_seen_position: np.ndarray | None = None
        #: Its velocity through the water then, m/s, body axes.
        self.last_seen_velocity = np.zeros(3)
        #: ODIN's displacement since the last sighting, m (dead-reckoned), same frame.
        self.displacement = np.zeros(3)
        #: Periods since the target was last seen.
        self.unseen_periods = 0
        self._last_percept: Any = None
        self._last_response = BehaviorResponse.idle()

    # -- the behavior ------------------------------------------------------------------------

    def respond(self, percept: Any, explore: bool = False) -> BehaviorResponse:
        """Update the memory from this percept, then the response: idle while the target is
        seen (or unseen for fewer than ``min_unseen_periods``), else a = 1 toward the predicted
        or searched place. ``explore`` is ignored (nothing is learnt)."""
        if percept is self._last_percept:  # the same period asked twice: no double update
            return self._last_response
        self._last_percept = percept
        self._last_response = self._update(percept)
        return self._last_response

    def _update(self, percept: Any) -> BehaviorResponse:
        cfg = self.config
        target = percept.target
        own = np.asarray(getattr(percept, "own_velocity", np.zeros(3)), dtype=float)
        if target.visible:
            self.last_seen_position = self._seen_position(percept)
            velocity = np.asarray(target.velocity, dtype=float)
            if self.velocity_input == "relative":
                velocity = velocity + own  # relative + ODIN's own = through the water
            self.last_seen_velocity = velocity
            self.displacement = np.zeros(3)
            self.unseen_periods = 0
            return BehaviorResponse.idle()
        # The period that just ended moved ODIN at about its velocity now.
        self.displacement = self.displacement + own * cfg.period_s
        self.unseen_periods += 1
        if self.unseen_periods < cfg.min_unseen_periods:
            return BehaviorResponse.idle()
        return BehaviorResponse(self._command(), 1.0)

    def _seen_position(self, percept: Any) -> np.ndarray:
        # The detection's position is not clipped; Table II's error is, to +-3 m.
        detection = getattr(percept, "detection", None)
        position = getattr(detection, "position_body", None)
        if position is not None and np.all(np.isfinite(position)):
            return np.array(position, dtype=float)
        return np.asarray(percept.target.error, dtype=float) + DESIRED_TARGET_POSITION_BODY

    def unseen_s(self) -> float:
        """Time since the last sighting, s."""
        return self.unseen_periods * self.config.period_s

    def predicted_target(self) -> np.ndarray:
        """Where the target should be now, m, in the sighting frame (module docstring)."""
        cfg = self.config
        if self.last_seen_position is None:  # never seen: it should be where it is wanted
            return DESIRED_TARGET_POSITION_BODY.copy()
        moved = self.last_seen_velocity * min(self.unseen_s(), cfg.predict_s)
        return self.last_seen_position + moved

    def goal(self) -> np.ndarray:
        """Where ODIN should be now, m, in the sighting frame: 5 m behind the predicted target,
        plus the search's offset once the prediction has run out."""
        cfg = self.config
        goal = self.predicted_target() - DESIRED_TARGET_POSITION_BODY
        searching = self.unseen_s() - cfg.predict_s
        if searching > 0:
            # Sweep first toward where the target was heading (else where it was last seen).
            predicted, heading = self.predicted_target(), self.last_seen_velocity
            first = (heading[1] or predicted[1] or 1.0, heading[2] or predicted[2] or 1.0)
            yz = spiral_offset(
                cfg.search_speed_mps * searching,
                cfg.search_step_m,
                cfg.search_half_extent_m,
                first,
            )
            back = cfg.backoff_m * min(1.0, searching / cfg.backoff_s)
            goal = goal + np.array([-back, yz[0], yz[1]])
        return goal

    def _command(self) -> np.ndarray:
        """Normalised velocity toward ``goal``: proportional, with the target's predicted
        velocity fed forward while it is extrapolated."""
        cfg = self.config
        velocity = cfg.gain_per_s * (self.goal() - self.displacement)
        if self.last_seen_position is not None and self.unseen_s() <= cfg.predict_s:
            velocity = velocity + self.last_seen_velocity
        v = velocity / MAX_SPEED
        norm = float(np.linalg.norm(v))
        if norm > cfg.max_command:
            v = v * (cfg.max_command / norm)
        return normalise(v)

    def rewards(self, percept: Any) -> np.ndarray:
        """Table II's critic (-1 on every DOF while the target is unseen): the reason the
        behavior is designed, not learnt (module docstring); it is not used."""
        if not percept.target.visible:
            return np.full(3, -1.0)
        return target_following_rewards(percept.target.error)

    def learn(self, prev: Any, applied: np.ndarray, new: Any) -> None:
        """Nothing to learn; the memory is updated in ``respond``, which sees every percept."""
