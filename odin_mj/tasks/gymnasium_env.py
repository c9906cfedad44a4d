"""Gymnasium view of the registered tasks: ``gymnasium.make("odin_mj/Follow-v0")`` and
``gymnasium.make("odin_mj/FollowX-v0")``, and any task registered with a ``gymnasium_name``
(``odin_mj.tasks.registry``, whose ids ``import odin_mj`` registers once Gymnasium loads).

``OdinGymEnv`` wraps the task's dm_control environment (``make_task_environment``, as
``suite.load`` makes it) and adds nothing to its loop: ``step`` is one ``env.step`` (one
behavior period, 1 s), ``reset`` one ``env.reset``. ``gymnasium.make(id, faults=Faults(...))``
adds faults (``odin_mj.tasks.faults``).

Observation: a float32 Box, the dm_control observation flattened in its spec's order, bounded
by what each sensor can read:

| observation | bound | why |
|---|---|---|
| target_error | +-3 m | Table II's codified range (the detector's error is clipped there) |
| target_velocity | +-0.3 m/s | Table II's codified range (the tracker's estimate is clipped) |
| target_visible | 0..1 | a flag |
| obstacle_centre | +-4 m | Table I's range (the sonar gravity centre is clipped there) |
| obstacle_activation | 0..1 | clip((4 - nearest) / 3, 0, 1) |
| sonar_ranges | 0..5 m | the echo limit; no return reads 5 m |
| velocity_body | +-1 m/s | ODIN cannot reach it: 4 x 8 N of thrust against its drag |
|  |  | (5 v + 70.7 v abs(v) N) tops out near 0.53 m/s in surge and 0.64 m/s in heave |

Observations are clipped to these bounds, which only acts with the optional sonar noise
(``PerceptionConfig.sonar_noise_m``: a range near 5 m may read a little over it).

Action: a Box in [-1, 1] (3 for Follow, the normalised body velocity; 1 for FollowX, the surge
command), or with ``discrete_actions=n`` ``np.linspace(-1, 1, n)`` per DOF (Discrete(n) for
FollowX, the paper's 21-action set for DQN; MultiDiscrete([n] * 3) for Follow).

Episodes (Fig. 11). A training episode is ``periods_per_episode`` periods (default: the task's
``TaskSpec.periods_per_episode``, 1000 for FollowX, 600 for Follow) from a fresh start at a random
time along the path. A task re-placement inside it (a target lost for 10 periods, or seen only at
the saturated 3 m error; ``odin_mj.tasks.follow``) ends the dm_env episode with discount 1, which is
``truncated=True`` here; the next ``reset`` performs that re-placement (the path keeps its clock and
the Fig. 11 episode goes on), so no transition across the jump is ever returned. A dm_env discount
of 0 would be ``terminated=True`` (no task of ours ends that way). The last period of the Fig. 11
episode is ``truncated=True`` with ``info["fig11_episode_return"]``, the sum of the rewards of its
periods (Fig. 11's accumulated reward), and the next ``reset`` is a fresh start. A
``reset(seed=...)``, ``reset(options={"fresh_start": True})`` or a reset before the episode ended is
a fresh start too.

Seeding: ``reset(seed=s)`` reseeds the task's ``random`` (the start times along the path) and
the perception's noise from ``s``, so the same seed and actions give the same trajectory.

``info`` of every step: ``critic`` (Table II's critic per DOF x, y, z, -1 on all while the
target is unseen; the reward is its mean over the task's DOFs), ``visible``, ``period`` (periods
since the fresh start), ``end_reason`` (the task's re-placement rule, "lost" or "explore";
"periods" at the end of a Fig. 11 episode; else None) and ``replaced`` (True when the next reset
re-places the vehicle).

``render_mode="rgb_array"``: ``render()`` returns the chase camera's view (H x W x 3 uint8).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from odin_mj.perception.camera import TARGET_ERROR_LIMIT_M, TARGET_VELOCITY_LIMIT_MPS
from odin_mj.perception.sonar import OBSTACLE_RANGE_M
from odin_mj.sim.names import CHASE_CAMERA
from odin_mj.sim.physics import SONAR_ECHO_LIMIT_M
from odin_mj.sim.render import CameraRenderer
from odin_mj.tasks.environment import make_task_environment
from odin_mj.tasks.faults import Faults
from odin_mj.tasks.mission import target_rewards
from odin_mj.tasks.registry import task_spec

__all__ = ["OdinGymEnv", "VELOCITY_BOUND_MPS"]

#: |velocity_body| bound, m/s: above anything ODIN's thrusters can reach (table above).
VELOCITY_BOUND_MPS = 1.0

#: (low, high) per element of each observation the suite's tasks give.
_BOUNDS = {
    "target_error": (-TARGET_ERROR_LIMIT_M, TARGET_ERROR_LIMIT_M),
    "target_velocity": (-TARGET_VELOCITY_LIMIT_MPS, TARGET_VELOCITY_LIMIT_MPS),
    "target_visible": (0.0, 1.0),
    "obstacle_centre": (-OBSTACLE_RANGE_M, OBSTACLE_RANGE_M),
    "obstacle_activation": (0.0, 1.0),
    "sonar_ranges": (0.0, SONAR_ECHO_LIMIT_M),
    "velocity_body": (-VELOCITY_BOUND_MPS, VELOCITY_BOUND_MPS),
}

_RESET_OPTIONS = frozenset({"fresh_start"})


class OdinGymEnv(gym.Env):
    """A registered task (``domain``/``task``, e.g. "odin"/"follow" or "odin"/"follow_x") as a
    Gymnasium environment (see the module's docstring for the spaces and the episode rules).

    Args:
        task: the task's name, e.g. "follow" or "follow_x".
        discrete_actions: None for a Box action; n >= 2 for n levels in [-1, 1] per DOF.
        periods_per_episode: a Fig. 11 episode's length in periods (default: the task's).
        render_mode: None or "rgb_array" (the chase camera).
        render_width, render_height: the rendered frame's size (px).
        own_velocity: FollowX only: observe ODIN's own surge velocity (default True, as
            odin-mj train); False leaves Table II's (x_t, v_xt) and the visibility flag.
        saturated_reset: FollowX only: a target seen only at the saturated 3 m error for 10
            periods re-places the vehicle too (default True, as odin-mj train).
        stop_when_unseen: apply the action times the target-following activation of the
            percept it was chosen on (0 while the target is unseen), as a behavior trained
            alone commands (``Behavior.solo_command``; odin-mj train). Default False: the
            action as given.
        task_kwargs: more keyword arguments for ``make_task_environment`` (e.g. ``config``).
        domain: the task's domain (default "odin").
        faults: faults added to the task's settings (``odin_mj.tasks.faults.Faults``).
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 1}

    def __init__(
        self,
        task: str = "follow",
        discrete_actions: int | None = None,
        periods_per_episode: int | None = None,
        render_mode: str | None = None,
        render_width: int = 320,
        render_height: int = 240,
        own_velocity: bool | None = None,
        saturated_reset: bool | None = None,
        stop_when_unseen: bool = False,
        task_kwargs: dict | None = None,
        domain: str = "odin",
        faults: Faults | None = None,
    ) -> None:
        super().__init__()
        spec = task_spec(domain, task)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if discrete_actions is not None and int(discrete_actions) < 2:
            raise ValueError(f"discrete_actions must be >= 2 or None, got {discrete_actions}")
        periods = spec.periods_per_episode if periods_per_episode is None else periods_per_episode
        if int(periods) < 1:
            raise ValueError(f"periods_per_episode must be >= 1, got {periods_per_episode}")
        kwargs = dict(task_kwargs or {})
        for name, value in (("own_velocity", own_velocity), ("saturated_reset", saturated_reset)):
            if value is not None:  # the task's own keywords (FollowX's); others refuse them
                kwargs[name] = bool(value)
        # The Fig. 11 episode ends here, not by dm_control's time limit: that one counts from
        # the last reset, a re-placement included, and would start afresh after it.
        kwargs["time_limit"] = float("inf")
        kwargs.setdefault("random", None)
        self.task_name = task
        self.periods_per_episode = int(periods)
        self.stop_when_unseen = bool(stop_when_unseen)
        self.render_mode = render_mode
        self.render_size = (int(render_width), int(render_height))
        self.dm_env = make_task_environment(spec, faults=faults, **kwargs)

        obs_spec = self.dm_env.observation_spec()
        self._keys = tuple(obs_spec)
        low = np.concatenate([np.full(obs_spec[k].shape, _BOUNDS[k][0]) for k in self._keys])
        high = np.concatenate([np.full(obs_spec[k].shape, _BOUNDS[k][1]) for k in self._keys])
        self.observation_space = spaces.Box(
            low.astype(np.float32), high.astype(np.float32), dtype=np.float32
        )
        self._low, self._high = self.observation_space.low, self.observation_space.high

        n_dof = self.dm_env.action_spec().shape[0]
        self._n_dof = n_dof
        if discrete_actions is None:
            self.levels = None
            self.action_space = spaces.Box(-1.0, 1.0, (n_dof,), dtype=np.float32)
        else:
            self.levels = np.linspace(-1.0, 1.0, int(discrete_actions))
            self.action_space = (
                spaces.Discrete(int(discrete_actions))
                if n_dof == 1
                else spaces.MultiDiscrete([int(discrete_actions)] * n_dof)
            )

        self._periods = 0
        self._return = 0.0
        self._replacement_pending = False
        self._needs_reset = True
        self._renderer = None
        self._closed = False

    # ------------------------------------------------------------------ helpers
    @property
    def task(self):  # noqa: ANN201 (an odin_mj.tasks.mission.OdinTask)
        """The dm_control task (its ``percept``, re-placement state and so on)."""
        return self.dm_env.task

    @property
    def next_reset_is_fresh(self) -> bool:
        """Whether a plain ``reset()`` now starts a new Fig. 11 episode (else it performs the
        task's pending re-placement)."""
        return not self._replacement_pending

    def _observation(self, observation: dict) -> np.ndarray:
        flat = np.concatenate([np.asarray(observation[k], dtype=float).ravel() for k in self._keys])
        return np.clip(flat.astype(np.float32), self._low, self._high)

    def _command(self, action: Any) -> np.ndarray:
        if self.levels is None:
            command = np.asarray(action, dtype=float).reshape(-1)
            if command.shape != (self._n_dof,):
                raise ValueError(f"action must have shape ({self._n_dof},), got {command.shape}")
        else:
            index = np.asarray(action).reshape(-1)
            if index.shape != (self._n_dof,) or not np.all(
                (index >= 0) & (index < len(self.levels)) & (index == np.round(index))
            ):
                raise ValueError(f"action must be {self._n_dof} level indices, got {action!r}")
            command = self.levels[index.astype(int)]
        if self.stop_when_unseen:
            command = command * self.task.percept.target.activation
        return command

    def _reseed(self, seed: int) -> None:
        """Reseed the task's draws and the perception's noise from ``seed`` (the perception
        is made again at the next reset, ``OdinTask.reseed``)."""
        task_seq, perception_seq = np.random.SeedSequence(seed).spawn(2)
        self.task.random.seed(task_seq.generate_state(4))
        self.task.reseed(int(perception_seq.generate_state(1)[0]))

    def _info(self, replaced: bool, end_reason: str | None) -> dict[str, Any]:
        percept = self.task.percept
        return {
            "critic": np.array(target_rewards(percept), dtype=float),
            "visible": bool(percept.target.visible),
            "period": self._periods,
            "end_reason": end_reason,
            "replaced": replaced,
        }

    # ------------------------------------------------------------------ the Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - _RESET_OPTIONS
        if unknown:
            raise ValueError(
                f"unknown reset options {sorted(unknown)}; have {sorted(_RESET_OPTIONS)}"
            )
        fresh = seed is not None or bool(options.get("fresh_start")) or self.next_reset_is_fresh
        if seed is not None:
            self._reseed(seed)
        if fresh:
            self.task.request_fresh_start()
            self._periods = 0
            self._return = 0.0
        time_step = self.dm_env.reset()  # a fresh start, or the pending re-placement
        self._replacement_pending = False
        self._needs_reset = False
        info = self._info(replaced=False, end_reason=None)
        info["fresh_start"] = fresh
        return self._observation(time_step.observation), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("the episode has ended (or not begun): call reset()")
        time_step = self.dm_env.step(self._command(action))
        reward = float(time_step.reward)
        self._periods += 1
        self._return += reward
        ended = time_step.last()
        terminated = bool(ended and time_step.discount == 0.0)
        fig11_end = self._periods >= self.periods_per_episode
        truncated = bool((ended and not terminated) or (fig11_end and not terminated))
        # A dm_env LAST with discount 1 is a task re-placement (the time limit is off): the
        # next reset performs it, unless the Fig. 11 episode ends here too.
        self._replacement_pending = bool(ended and not terminated and not fig11_end)
        self._needs_reset = terminated or truncated
        end_reason = self.task.end_reason if ended else None
        if fig11_end and end_reason is None:
            end_reason = "periods"
        info = self._info(self._replacement_pending, end_reason)
        if fig11_end:
            info["fig11_episode_return"] = self._return
        observation = self._observation(time_step.observation)
        return observation, reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        if self._renderer is None:
            width, height = self.render_size
            self._renderer = CameraRenderer(self.dm_env.physics, CHASE_CAMERA, width, height)
        return self._renderer.render()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.task.close()
