"""A 1-D kinematic stand-in for the x DOF of the target following behavior (Table II, Fig. 11).

The stand-in keeps what matters to the learner and nothing else: the tracking error, a target
whose speed changes within [-0.2, 0.2] m/s (section V), a vehicle whose velocity lags its
set-point, Table II's critic and 1000-iteration episodes at the 1 s sample time. It lets the
learning algorithm be studied in seconds instead of simulator hours (training/standin_ablation.py).

Dynamics, one iteration = one behavior period dt:

- Target: moves at a speed v_t that is piecewise constant ("segments": each segment lasts a
  duration drawn uniformly from ``segment_s`` and has a speed drawn uniformly from
  [-0.2, 0.2] m/s) or a reflected random walk ("random_walk": v_t += N(0, walk_sigma^2) each
  step, reflected at +-0.2 m/s).
- Vehicle: its velocity v follows the set-point u = a * v_max through a first-order lag of time
  constant ``lag_tau``, integrated exactly over the step with u held constant.
- Error: e = target_pos - vehicle_pos - 5 m (Table II: "errors between the target position and
  the target desired location"); it is observed clipped to [-3, 3] m (the table's range).
- Velocity input: "relative" (default) observes v_t - v, the rate of change of e, which is what a
  camera on the vehicle measures; (e, de/dt) is the state of the error dynamics except for the
  vehicle's own lag, so a greedy policy on it is a PD law. "absolute" observes v_t, the target's
  velocity over ground: then the vehicle's own (lagging) velocity is hidden and the input is not
  Markov, because the same (e, v_t) is met with the vehicle moving at different speeds. Both are
  clipped to Table II's [-0.3, 0.3] m/s.
- Reward: Table II's critic on the observed error of the new state.
- Start of an episode: ``start="zero"``, e = 0 with the vehicle at rest, or ``"uniform"``,
  e ~ U(-3, 3). When |e| reaches the clip (the target leaves the camera's range), ``on_lost``
  decides: "none" (an online robot: nothing is reset, the observation stays clipped), "reset"
  (the lost transition is learnt as it happened, then the episode goes on from a fresh start,
  as when the target is re-acquired) or "clamp" (the true error is held at +-3 m, as if the target
  could not get farther, e.g. a pool wall).

All randomness comes from the environment's own seeded generator.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from odin_mj.behavior.behaviors import target_following_reward
from odin_mj.learning.config import NQLConfig
from odin_mj.learning.learner import NeuralQLearner

__all__ = [
    "StandinConfig",
    "TargetFollowing1D",
    "proportional_policy",
    "run_policy",
    "run_trial",
]


@dataclass(frozen=True)
class StandinConfig:
    """Parameters of the 1-D stand-in; defaults follow the paper where it gives a number."""

    dt: float = 1.0
    """Sample time of the behaviors, s (section V: "sample time=1s")."""

    v_max: float = 1.0 / 3.0
    """ODIN's maximum velocity, m/s: a normalised action of 1 commands v_max (section V:
    0.2 m/s is 60 % of the maximum)."""

    lag_tau: float = 1.5
    """Time constant of the vehicle velocity's first-order lag behind its set-point, s
    (assumption: ODIN's velocity controller and thrusters; 1-2 s)."""

    offset: float = 5.0
    """Desired distance to the target along x, m (section IV: x = 5)."""

    error_clip: float = 3.0
    """Observed error range, m (Table II: [-3, 3] m)."""

    velocity_clip: float = 0.3
    """Observed velocity range, m/s (Table II: [-0.3, 0.3] m/s)."""

    target_speed_max: float = 0.2
    """Largest target speed, m/s (section V: between 0 and 0.2 m/s)."""

    target_motion: str = "segments"
    """"segments" (piecewise-constant speed) or "random_walk" (reflected random walk)."""

    segment_s: tuple[float, float] = (10.0, 40.0)
    """Range of the durations of constant-speed segments, s (assumption)."""

    walk_sigma: float = 0.02
    """Standard deviation of the random walk's speed step per iteration, m/s (assumption)."""

    velocity: str = "relative"
    """Observed velocity input: "relative" (v_t - v, de/dt) or "absolute" (v_t)."""

    start: str = "zero"
    """Episode start: "zero" (e = 0, vehicle at rest) or "uniform" (e ~ U(-3, 3) m)."""

    on_lost: str = "none"
    """When |e| reaches error_clip: "none", "reset" or "clamp" (see the module docstring)."""

    episode_length: int = 1000
    """Iterations per episode (section V: 10 episodes of 1000 iterations)."""

    def __post_init__(self) -> None:
        choices = {
            "target_motion": ("segments", "random_walk"),
            "velocity": ("relative", "absolute"),
            "start": ("zero", "uniform"),
            "on_lost": ("none", "reset", "clamp"),
        }
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict."""
        return {
            k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()
        }


class TargetFollowing1D:
    """The x DOF of target following as a seeded, deterministic 1-D environment.

    Observation: (x_t, v_xt) = (error clipped to [-3, 3] m, velocity clipped to [-0.3, 0.3]
    m/s), Table II's inputs. Action: normalised velocity set-point in [-1, 1].
    """

    def __init__(self, config: StandinConfig | None = None, seed: int = 0) -> None:
        self.config = StandinConfig() if config is None else config
        self.rng = np.random.default_rng(seed)
        self._decay = math.exp(-self.config.dt / self.config.lag_tau)
        self.error = 0.0
        self.vehicle_velocity = 0.0
        self.target_velocity = 0.0
        self._segment_left = 0.0
        self.reset()

    def reset(self) -> np.ndarray:
        """Start an episode (``start`` rule); returns the first observation."""
        cfg = self.config
        self.error = 0.0 if cfg.start == "zero" else float(self.rng.uniform(-1, 1)) * cfg.error_clip
        self.vehicle_velocity = 0.0
        self._new_target_speed()
        return self.observation()

    def _new_target_speed(self) -> None:
        cfg = self.config
        self.target_velocity = float(self.rng.uniform(-1, 1)) * cfg.target_speed_max
        self._segment_left = float(self.rng.uniform(*cfg.segment_s))

    def observation(self) -> np.ndarray:
        """(x_t, v_xt): clipped error, m, and clipped velocity estimate, m/s (Table II)."""
        cfg = self.config
        v = self.target_velocity
        if cfg.velocity == "relative":
            v = v - self.vehicle_velocity
        return np.array(
            [
                min(max(self.error, -cfg.error_clip), cfg.error_clip),
                min(max(v, -cfg.velocity_clip), cfg.velocity_clip),
            ]
        )

    def step(self, action: float) -> tuple[np.ndarray, float, bool]:
        """Apply a normalised velocity set-point for one period: (observation, reward, lost).

        ``lost`` is True when |e| has reached ``error_clip`` (the target left the camera's
        range). The transition into the lost state is reported as it is (clipped observation,
        reward -1); with ``on_lost="reset"`` the caller then calls ``reset()`` before acting
        again, so no learning sample ever jumps from a lost state to a fresh start.
        """
        cfg = self.config
        u = min(max(float(action), -1.0), 1.0) * cfg.v_max
        v0 = self.vehicle_velocity
        # Exact integral of the first-order lag with the set-point held over the step.
        displacement = u * cfg.dt + (v0 - u) * cfg.lag_tau * (1.0 - self._decay)
        self.vehicle_velocity = u + (v0 - u) * self._decay
        self.error += self.target_velocity * cfg.dt - displacement
        self._advance_target()
        lost = abs(self.error) >= cfg.error_clip
        if lost and cfg.on_lost == "clamp":
            self.error = math.copysign(cfg.error_clip, self.error)
        obs = self.observation()
        return obs, target_following_reward(float(obs[0])), lost

    def next_observation(self, obs: np.ndarray, lost: bool) -> np.ndarray:
        """The observation to act on after a step: a fresh start after a loss under
        ``on_lost="reset"``, otherwise ``obs``."""
        return self.reset() if lost and self.config.on_lost == "reset" else obs

    def _advance_target(self) -> None:
        cfg = self.config
        if cfg.target_motion == "segments":
            self._segment_left -= cfg.dt
            if self._segment_left <= 0.0:
                self._new_target_speed()
            return
        v = self.target_velocity + float(self.rng.normal(0.0, cfg.walk_sigma))
        vmax = cfg.target_speed_max
        if abs(v) > vmax:  # reflect at the speed limits
            v = math.copysign(2.0 * vmax - abs(v), v)
        self.target_velocity = v


def proportional_policy(
    obs: np.ndarray, kp: float = 1.0, kd: float = 1.0, v_max: float = 1.0 / 3.0
) -> float:
    """Hand-written PD law on (x_t, v_xt): the reference the learners are compared with.

    The set-point is kp * e + kd * de/dt in m/s (kp in 1/s, kd dimensionless) divided by v_max;
    with the relative velocity input this matches the target speed and closes the error.
    """
    return float(np.clip((kp * obs[0] + kd * obs[1]) / v_max, -1.0, 1.0))


def _seeds(seed: int) -> tuple[int, int]:
    learner_seed, env_seed = np.random.SeedSequence(seed).generate_state(2)
    return int(learner_seed), int(env_seed)


def run_trial(
    config: NQLConfig,
    env_config: StandinConfig | None = None,
    seed: int = 0,
    episodes: int = 10,
) -> list[float]:
    """One learning trial (Fig. 11): accumulated reward of each episode, with exploration.

    The learner acts epsilon-greedily and updates after every iteration, as online on the robot;
    the environment is reset at the start of each episode, the learner never.
    """
    learner_seed, env_seed = _seeds(seed)
    learner = NeuralQLearner(2, config, learner_seed)
    env = TargetFollowing1D(env_config, env_seed)
    totals = []
    for _ in range(episodes):
        obs = env.reset()
        total = 0.0
        for _ in range(env.config.episode_length):
            action = learner.act(obs, explore=True)
            next_obs, reward, lost = env.step(action)
            learner.update(obs, action, reward, next_obs)
            total += reward
            obs = env.next_observation(next_obs, lost)
        totals.append(total)
    return totals


def run_policy(
    policy: Callable[[np.ndarray], float],
    env_config: StandinConfig | None = None,
    seed: int = 0,
    episodes: int = 10,
    epsilon: float = 0.2,
    n_actions: int = 21,
) -> list[float]:
    """Accumulated reward per episode of a fixed policy with the learners' epsilon exploration.

    The policy's output is snapped to the finite action set, and with probability epsilon a
    uniformly random action of the set is applied instead, as ``NeuralQLearner.act`` does.
    """
    _, env_seed = _seeds(seed)
    env = TargetFollowing1D(env_config, env_seed)
    rng = np.random.default_rng(seed)
    levels = np.linspace(-1.0, 1.0, n_actions)
    totals = []
    for _ in range(episodes):
        obs = env.reset()
        total = 0.0
        for _ in range(env.config.episode_length):
            if rng.random() < epsilon:
                action = float(levels[rng.integers(n_actions)])
            else:
                action = float(levels[np.argmin(np.abs(levels - policy(obs)))])
            obs, reward, lost = env.step(action)
            total += reward
            obs = env.next_observation(obs, lost)
        totals.append(total)
    return totals
