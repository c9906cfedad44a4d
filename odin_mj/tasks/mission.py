"""The target-following mission as dm_control tasks: one behavior period is one environment step.

dm_control's order (``dm_control.rl.control.Environment.step``): ``Task.before_step`` sets the
velocity set-point from the action, ``physics.step`` runs the period underneath (the velocity
controller at 20 Hz and MuJoCo at 200 Hz, the target moving along its path: ``Vehicle.advance``),
and ``Task.after_step`` reads the camera and the sonars once (``Perception.sense``). The task
keeps that percept (``task.percept``); observations, the reward and the end of an episode come
from it.

Re-placements (the paper is silent; training only) end the dm_env episode: the step that
triggers one returns the percept the vehicle really reached, as a LAST step with discount 1
(a truncation), and the next ``reset`` puts the vehicle at its new place. So no transition
across a jump is ever seen by a learner or scored (``odin_mj.tasks.episode``).

- ``FollowTask``: follow the target 5 m ahead (section IV). With ``TaskConfig.lost_reset_periods``
  a target not seen for that many periods re-places the vehicle behind it; with
  ``replace_every`` the vehicle is re-placed with a random target error every so many periods
  (an exploration schedule).
- ``AvoidTask``: obstacle avoidance alone (its training): start anywhere in the pool, restart
  elsewhere after ``stuck_reset_periods`` periods pinned against a face.

All randomness comes from the task's ``random`` (dm_control's convention) and the perception's
seed.
"""

from __future__ import annotations

import collections
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from dm_control.suite import base
from dm_env import specs

from odin_mj.behavior.behaviors import obstacle_rewards, target_rewards
from odin_mj.perception.camera import DESIRED_TARGET_POSITION_BODY, TARGET_ERROR_LIMIT_M
from odin_mj.perception.pipeline import Percept, Perception, PerceptionConfig
from odin_mj.sim.control import MAX_SPEED_MPS, ControllerConfig
from odin_mj.sim.current import CurrentConfig, make_current
from odin_mj.sim.physics import SONAR_ECHO_LIMIT_M, OdinPhysics
from odin_mj.sim.vehicle import Vehicle
from odin_mj.tasks.paths import SHIPPED_PATHS, TargetPath, load_shipped_path

__all__ = [
    "AvoidTask",
    "FollowTask",
    "MissionConfig",
    "OdinTask",
    "load_path",
    "make_physics",
    "target_rewards",
    "obstacle_rewards",
]

#: The interior of the pool where a vehicle may be put down for obstacle-avoidance training
#: (m, world frame): 0.7 m from every wall, the floor and the surface (hull radius 0.3 m + 0.4 m).
_AVOID_START_LOW = np.array([-7.3, -9.3, -7.3])
_AVOID_START_HIGH = np.array([7.3, 9.3, -0.7])


def load_path(path: str | Path) -> TargetPath:
    """A shipped path by name (``paths.SHIPPED_PATHS``) or a CSV file of waypoints t,x,y,z."""
    text = str(path)
    if text in SHIPPED_PATHS:
        return load_shipped_path(text)
    return TargetPath.from_csv(text)


@dataclass(frozen=True)
class MissionConfig:
    """Everything a mission or training run is made of, nested: the low-level controller, the
    perception (tracker included) and the task's own settings. Defaults are the paper's
    mission; ``to_dict`` is what a run writes beside its results."""

    period_s: float = 1.0  #: behavior sample time (section V)
    controller: str = "adaptive"  #: low-level velocity controller ("adaptive" or "pid")
    control: ControllerConfig = field(default_factory=ControllerConfig)  #: its gains
    target_path: str = "default"  #: shipped path name or CSV
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    #: The water's current (world frame), constant or random (odin_mj.sim.current); None =
    #: still water, the paper's pool. Stepped once per control tick (``Vehicle.advance``).
    current: CurrentConfig | None = None
    failed_thruster: int | None = None  #: 0-based index of a failed thruster (fault), or None
    #: (start s, duration s): the camera loses the target for that window (fault), or None.
    target_lost: tuple[float, float] | None = None
    #: Re-place the vehicle behind the target after this many periods without seeing it
    #: (training only: an episode must not idle once the target is gone); 0 = never.
    lost_reset_periods: int = 0
    #: Training only: with ``lost_reset_periods``, a target seen at the end of Table II's input
    #: range (|error| = 3 m on some axis, where the state no longer changes with distance) also
    #: counts as lost: the learner cannot tell 8 m from 20 m there, so an episode that drifts
    #: out of range would otherwise idle until the camera loses the target.
    saturated_counts_as_lost: bool = False
    #: Training only: every this many periods re-place the vehicle with a random target error,
    #: uniform in +-``replace_offset_m`` along ``replace_dofs`` (0 = never).
    replace_every: int = 0
    replace_offset_m: float = 2.5  #: half-range of that error (m); 2.5 m keeps it in view
    replace_dofs: tuple[int, ...] = (0, 1, 2)  #: body axes of the random error
    #: The DOFs whose Table II critic the environment's reward averages.
    reward_dofs: tuple[int, ...] = (0, 1, 2)
    #: Periods ODIN holds still after a fresh start (not a re-placement) before the first
    #: observation, while the target moves on: the tracker has two detections by then, so the
    #: first observation carries the target's motion at the drawn start (0 = observe at once,
    #: the mission's). Like any reset, these periods are neither learnt from nor scored.
    settle_periods: int = 0
    #: A fresh start puts the target this far (m, half-range, uniform) off its desired place
    #: along ``replace_dofs``: inside Table II's +1 band (0.5 m), so an episode still starts
    #: "following", but no two starts are the same (0 = exactly at 5 m, the mission's).
    start_offset_m: float = 0.0
    #: Obstacle-avoidance training: restart elsewhere after this many periods touching the pool
    #: (every action scores -1 there until 1.6 m away, which epsilon-greedy steps rarely reach).
    stuck_reset_periods: int = 5

    def __post_init__(self) -> None:
        if not (np.isfinite(self.period_s) and self.period_s > 0):
            raise ValueError(f"period_s must be positive, got {self.period_s}")
        if self.failed_thruster is not None and not 0 <= self.failed_thruster < 8:
            raise ValueError(f"failed_thruster must be in 0..7, got {self.failed_thruster}")
        for name in (
            "lost_reset_periods",
            "replace_every",
            "stuck_reset_periods",
            "settle_periods",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def make_physics(config: MissionConfig) -> OdinPhysics:
    """The pool's physics with ODIN's low-level loop attached (``physics.vehicle``)."""
    physics = OdinPhysics.from_pool()
    vehicle = Vehicle(physics, config.controller, config.control)
    if config.failed_thruster is not None:
        vehicle.fail_thruster(config.failed_thruster)
    return physics


class _PathSchedule:
    """The target along its path, the path's clock ``path_time0`` s ahead of the physics'."""

    def __init__(self, path: TargetPath, path_time0: float = 0.0) -> None:
        self.path = path
        self.path_time0 = float(path_time0)

    def positions(self, start_time: float, offsets: np.ndarray) -> np.ndarray:
        return self.path.position((self.path_time0 + start_time) + offsets)


class OdinTask(base.Task):
    """What the mission's tasks share: the period's set-point, perception and observations.

    | observation | shape | unit | source |
    |---|---|---|---|
    | target_error | 3 | m | camera: target (body) - (5, 0, 0), clipped [-3, 3] (Table II) |
    | target_velocity | 3 | m/s | alpha-beta tracker, clipped [-0.3, 0.3] (Table II) |
    | target_visible | 1 | 0/1 | detection this period (target following's activation) |
    | obstacle_centre | 3 | m | sonar gravity centre per axis, [-4, 4] (Table I) |
    | obstacle_activation | 1 | - | clip((4 - nearest) / 3, 0, 1) (Table I, text's reading) |
    | sonar_ranges | 8 | m | first echo per beam; no return reads 5.0 (SONAR_ECHO_LIMIT_M) |
    | velocity_body | 3 | m/s | hull-centre velocity, body frame, as the navigation measures it |

    Action: normalised body velocity (3,), each in [-1, 1] (x ODIN's 1/3 m/s maximum).
    """

    def __init__(
        self,
        config: MissionConfig,
        path: TargetPath,
        seed: int = 0,
        random: int | np.random.RandomState | None = None,
    ) -> None:
        super().__init__(random=random)
        self.config = config
        self.path = path
        self.schedule = _PathSchedule(path)
        self.seed = int(seed)
        self.perception: Perception | None = None
        self.percept: Percept | None = None
        #: Why the current dm_env episode ends (after ``get_termination``), or None.
        self.end_reason: str | None = None
        #: Re-placements done since the last fresh start.
        self.replacements = 0
        self._next_replacement: np.ndarray | None = None
        self._replace_clock = 0.0
        #: Where the task draws its start times and offsets; the training runner gives each
        #: training episode its own seeded generator (``seed_episode``), otherwise ``random``.
        self._rng: np.random.Generator | None = None

    def seed_episode(self, rng: np.random.Generator | None) -> None:
        """Draw the next starts from ``rng`` (None: from the task's ``random``)."""
        self._rng = rng

    def _uniform(self, low, high, size=None):  # noqa: ANN001, ANN202
        source = self._rng if self._rng is not None else self.random
        return source.uniform(low, high, size)

    def _schedule_replacement(self, physics: OdinPhysics, offset_body: np.ndarray) -> None:
        self._next_replacement = np.asarray(offset_body, dtype=float)
        self._replace_clock = self.schedule.path_time0 + float(physics.data.time)

    # ------------------------------------------------------------------ set-up
    def _bind(self, physics: OdinPhysics) -> None:
        if self.perception is None:
            self.perception = Perception(physics, self.config.perception, self.seed)
            physics.vehicle.target_schedule = self.schedule
            if self.config.current is not None:  # still water: nothing to step every tick
                physics.vehicle.current = make_current(self.config.current, self.seed)

    @property
    def path_time(self) -> float:
        return self.schedule.path_time0

    def request_fresh_start(self) -> None:
        """Make the next ``reset`` a fresh start (not a pending re-placement)."""
        self._next_replacement = None

    def initialize_episode(self, physics: OdinPhysics) -> None:
        self._bind(physics)
        replacement = self._next_replacement
        self._next_replacement = None
        physics.reset_to_neutral()
        physics.vehicle.reset()  # the current starts again too (a fresh draw of its process)
        self.perception.reset()
        self.end_reason = None
        if replacement is None:
            self.replacements = 0
            self._fresh_start(physics)
        else:
            self.replacements += 1
            # The path keeps its clock across the re-placement; MuJoCo's restarts at 0.
            self.schedule.path_time0 = self._replace_clock
            self._place_behind_target(physics, replacement)
        self._after_reset(physics)

    def _fresh_start(self, physics: OdinPhysics) -> None:
        raise NotImplementedError

    def _after_reset(self, physics: OdinPhysics) -> None:
        self.percept = self.perception.sense(self.config.period_s)

    def _place_behind_target(
        self, physics: OdinPhysics, offset_body: np.ndarray | None = None
    ) -> None:
        """Vehicle at rest where the target's error is ``offset_body`` (m, body frame)."""
        target = self.path.position(self.schedule.path_time0 + float(physics.data.time))
        physics.set_target_position_world(target)
        desired = DESIRED_TARGET_POSITION_BODY.copy()
        if offset_body is not None:
            desired = desired + offset_body  # the target's error starts at offset_body
        rotation = physics.rotation_world()
        physics.data.qpos[:3] = target - rotation @ desired
        physics.data.qvel[:] = 0.0
        physics.forward()

    # ------------------------------------------------------------------ the period
    def before_step(self, action, physics: OdinPhysics) -> None:  # noqa: ANN001
        velocity = np.asarray(action, dtype=float)
        if velocity.shape != (3,) or not np.isfinite(velocity).all():
            raise ValueError(f"velocity command must be 3 finite values, got {velocity!r}")
        physics.vehicle.setpoint_body = np.clip(velocity, -1.0, 1.0) * MAX_SPEED_MPS

    def after_step(self, physics: OdinPhysics) -> None:
        lost = self.config.target_lost
        t = float(physics.data.time)
        self.perception.target_hidden = lost is not None and lost[0] <= t < lost[0] + lost[1]
        self.percept = self.perception.sense(self.config.period_s)

    def get_termination(self, physics: OdinPhysics) -> float | None:
        """1.0 (a truncation) when a re-placement rule fires; the re-placement itself happens
        at the next ``reset``."""
        return None

    # ------------------------------------------------------------------ specs
    def action_spec(self, physics: OdinPhysics) -> specs.BoundedArray:
        return specs.BoundedArray(
            (3,), np.float64, np.full(3, -1.0), np.full(3, 1.0), name="velocity"
        )

    _OBSERVATION_SIZES = collections.OrderedDict(
        target_error=3,
        target_velocity=3,
        target_visible=1,
        obstacle_centre=3,
        obstacle_activation=1,
        sonar_ranges=8,
        velocity_body=3,
    )

    def observation_spec(self, physics: OdinPhysics) -> collections.OrderedDict:
        return collections.OrderedDict(
            (k, specs.Array((n,), np.float64, name=k)) for k, n in self._OBSERVATION_SIZES.items()
        )

    def get_observation(self, physics: OdinPhysics) -> collections.OrderedDict:
        p = self.percept
        ranges = np.where(np.isfinite(p.sonar_ranges), p.sonar_ranges, SONAR_ECHO_LIMIT_M)
        return collections.OrderedDict(
            target_error=np.array(p.target.error, dtype=float),
            target_velocity=np.array(p.target.velocity, dtype=float),
            target_visible=np.array([float(p.target.visible)]),
            obstacle_centre=np.array(p.obstacle.centre, dtype=float),
            obstacle_activation=np.array([p.obstacle.activation], dtype=float),
            sonar_ranges=np.array(ranges, dtype=float),
            velocity_body=np.array(p.own_velocity, dtype=float),
        )

    def close(self) -> None:
        if self.perception is not None:
            self.perception.close()


class FollowTask(OdinTask):
    """Follow the moving target 5 m ahead (section IV).

    Reward: the mean over ``reward_dofs`` of Table II's critic (-1 on every DOF while the target
    is not seen), in [-1, 1]: the paper's units, so an episode's return is Fig. 11's
    accumulated reward.
    """

    def __init__(
        self,
        config: MissionConfig,
        path: TargetPath | None = None,
        seed: int = 0,
        random: int | np.random.RandomState | None = None,
        path_time0: float | None = None,
    ) -> None:
        """``path_time0``: where along the path a fresh start begins (s); None draws it from
        ``random`` over the path's period."""
        super().__init__(
            config, path if path is not None else load_path(config.target_path), seed, random
        )
        self.start_time = path_time0
        self._unseen = 0
        self._periods = 0

    def _fresh_start(self, physics: OdinPhysics) -> None:
        start = self.start_time
        if start is None:
            start = float(self._uniform(0.0, self.path.period))
        self.schedule.path_time0 = float(start)
        self._unseen = 0
        self._periods = 0
        if self.config.replace_every:
            offset = self._exploration_offset()
        elif self.config.start_offset_m:
            offset = self._exploration_offset(self.config.start_offset_m)
        else:
            offset = None
        self._place_behind_target(physics, offset)

    def _exploration_offset(self, half_range: float | None = None) -> np.ndarray:
        mask = np.zeros(3)
        mask[list(self.config.replace_dofs)] = 1.0
        c = self.config.replace_offset_m if half_range is None else half_range
        return self._uniform(-c, c, 3) * mask

    def _after_reset(self, physics: OdinPhysics) -> None:
        self._unseen = 0
        super()._after_reset(physics)
        if self.replacements == 0 and self.config.settle_periods:
            physics.vehicle.setpoint_body = np.zeros(3)
            vehicle = physics.vehicle
            per_period = round(self.config.period_s / vehicle.control_period_s)
            physics.step(vehicle.substeps * per_period * self.config.settle_periods)
            self.percept = self.perception.sense(self.config.period_s)

    def after_step(self, physics: OdinPhysics) -> None:
        super().after_step(physics)
        self._periods += 1
        cfg = self.config
        if cfg.lost_reset_periods:
            p = self.percept
            seen = p.target.visible and not (
                cfg.saturated_counts_as_lost
                and np.abs(p.target.error).max() >= TARGET_ERROR_LIMIT_M
            )
            self._unseen = 0 if seen else self._unseen + 1
            if self._unseen >= cfg.lost_reset_periods:
                self.end_reason = "lost"
                self._schedule_replacement(physics, np.zeros(3))
        if cfg.replace_every and self._periods % cfg.replace_every == 0:
            self.end_reason = "explore"  # its random error replaces a lost target's zero one
            self._schedule_replacement(physics, self._exploration_offset())

    def get_termination(self, physics: OdinPhysics) -> float | None:
        return 1.0 if self._next_replacement is not None else None

    def get_reward(self, physics: OdinPhysics) -> float:
        return float(np.mean(target_rewards(self.percept)[list(self.config.reward_dofs)]))


class AvoidTask(OdinTask):
    """Obstacle avoidance alone: start anywhere in the pool (often near a face), the target
    parked out of the way. Reward: the mean over ``reward_dofs`` of Table I's critic."""

    #: The target's parking place: behind the far wall's side of the pool, near the surface.
    PARKED_TARGET = TargetPath.from_waypoints(np.array([[0, 0, 9.0, -0.6], [100, 0, 9.0, -0.6]]))

    def __init__(
        self,
        config: MissionConfig,
        seed: int = 0,
        random: int | np.random.RandomState | None = None,
    ) -> None:
        super().__init__(config, self.PARKED_TARGET, seed, random)
        self._stuck = 0
        self._periods = 0

    def initialize_episode(self, physics: OdinPhysics) -> None:
        self._next_replacement = None  # every start is a fresh one, somewhere in the pool
        super().initialize_episode(physics)

    def _fresh_start(self, physics: OdinPhysics) -> None:
        self.schedule.path_time0 = 0.0
        physics.set_target_position_world(self.path.position(0.0))
        physics.data.qpos[:3] = self._uniform(_AVOID_START_LOW, _AVOID_START_HIGH)
        physics.forward()
        self._stuck = 0
        self._periods = 0

    def _after_reset(self, physics: OdinPhysics) -> None:
        # The first percept after one period at rest: the sonars' state of the start.
        physics.vehicle.setpoint_body = np.zeros(3)
        physics.step(
            physics.vehicle.substeps
            * round(self.config.period_s / physics.vehicle.control_period_s)
        )
        self.percept = self.perception.sense(self.config.period_s)

    def after_step(self, physics: OdinPhysics) -> None:
        super().after_step(physics)
        self._periods += 1
        self._stuck = self._stuck + 1 if physics.pool_contacts() else 0
        if self._stuck >= self.config.stuck_reset_periods:
            self.end_reason = "stuck"
        elif self.config.replace_every and self._periods % self.config.replace_every == 0:
            self.end_reason = "explore"

    def get_termination(self, physics: OdinPhysics) -> float | None:
        return 1.0 if self.end_reason is not None else None

    def get_reward(self, physics: OdinPhysics) -> float:
        return float(np.mean(obstacle_rewards(self.percept)[list(self.config.reward_dofs)]))
