"""The mission as a dm_control suite domain, ``odin``: ``load("odin", "follow" | "follow_x")``.

``follow``: the target-following mission (section IV) on the shipped ``default`` path, 600 s
episodes, the observation table in ``odin_mj.tasks.mission.OdinTask`` (target error and speed
estimate, visibility, obstacle centre and activation, the eight sonar ranges, ODIN's own body
velocity). Action: the normalised body velocity (3,), each in [-1, 1] (x ODIN's 1/3 m/s).
Reward: the mean over x, y, z of Table II's critic, -1 on every DOF while the target is not
seen. One step is one behavior period (1 s): the target moves and the velocity controller
(20 Hz) and MuJoCo (200 Hz) run underneath (``dm_control.rl.control.Environment.step``).

``follow_x``: Fig. 11's training task, target following along x alone. The target moves along
the vehicle's x axis only (0-0.2 m/s, ``paths.training_path("x")``); observation
``target_error``, ``target_velocity``, ``velocity_body`` (x components, Table II's inputs and
ODIN's own surge speed); action (1,): the surge command in [-1, 1], sway
and heave held at 0. Reward: Table II's critic on x. Episodes of 1000 periods (Fig. 11's
iterations); a target lost, or seen only at the 3 m end of Table II's range, for 10 periods
ends the episode (a truncation) and the next reset puts ODIN back behind it.

Every task of the registry (``odin_mj.tasks.registry``) loads by name, one's own registered
there too; the tables below list the ``listed`` ones registered when this module was imported
(``follow`` and ``follow_x``). ``load(..., faults=Faults(...))`` adds faults
(``odin_mj.tasks.faults``).

Rewards are the paper's critic, in [-1, 1]: these tasks are not in ``BENCHMARKING``, whose
invariant (dm_control's suite tests) is a reward in [0, 1]. Both are in ``REWARD_VIZ``: with
``visualize_reward`` the hull and camera housing take the reward's colour (dm_control's
"self" and "effector" materials). dm_control's own suite tests run on this loader
(tests/test_dm_control_suite.py). ``task_kwargs={"random": seed}`` makes an environment
reproducible (an integer seeds the start draws and the perception; a ``RandomState`` both
through it); ``environment_kwargs`` go to ``control.Environment`` (``flat_observation``).

    from odin_mj import suite
    env = suite.load("odin", "follow", task_kwargs={"random": 0})
    policy = suite.BehaviorController("hybrid")
    time_step = env.reset()
    while not time_step.last():
        time_step = env.step(policy(time_step))
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator, Mapping

import dm_env
import numpy as np
from dm_control.rl import control

from odin_mj.behavior.agent import WEIGHTS_DIR, load_agent
from odin_mj.perception.camera import TargetState
from odin_mj.perception.pipeline import Percept
from odin_mj.perception.sonar import ObstacleState
from odin_mj.sim.limits import WrongType, check_bool
from odin_mj.tasks.environment import make_task_environment
from odin_mj.tasks.faults import Faults
from odin_mj.tasks.follow import Follow, FollowX
from odin_mj.tasks.registry import TASKS, task_spec

__all__ = [
    "ALL_TASKS",
    "BENCHMARKING",
    "REWARD_VIZ",
    "SUITE",
    "TASKS_BY_DOMAIN",
    "BehaviorController",
    "Faults",
    "Follow",
    "FollowX",
    "load",
    "percept_from_observation",
]


def percept_from_observation(observation: dict) -> Percept:
    """A percept rebuilt from a ``follow`` observation, for behaviors acting on dm_env
    observations alone (the detection, frame and raw ranges are not in it)."""
    visible = bool(observation["target_visible"][0] > 0.5)
    target = TargetState(
        error=np.array(observation["target_error"], dtype=float),
        velocity=np.array(observation["target_velocity"], dtype=float),
        visible=visible,
        activation=1.0 if visible else 0.0,
    )
    centre = np.array(observation["obstacle_centre"], dtype=float)
    obstacle = ObstacleState(
        centre=centre,
        axis_distance=np.abs(centre),
        nearest_m=float("nan"),
        activation=float(observation["obstacle_activation"][0]),
        n_returns=-1,
    )
    ranges = np.array(observation.get("sonar_ranges", np.full(8, np.inf)), dtype=float)
    return Percept(target, obstacle, None, ranges, None, np.array(observation["velocity_body"]))


class BehaviorController:
    """The behavior-based controller (Fig. 6) as a dm_env policy: time step -> action.

    The learnt behaviors and a coordinator, acting on the ``follow`` observation alone (as a
    percept, ``percept_from_observation``). The action is the coordinated velocity times the
    coordinated activation, as in the mission. The environment's perception must give the
    target speed as the weights learnt it (``self.agent.velocity_input``; the shipped weights:
    "water", the default).
    """

    def __init__(self, coordinator: str = "hybrid", weights: str | None = None, agent=None):  # noqa: ANN001
        self.agent = agent if agent is not None else load_agent(weights or WEIGHTS_DIR, coordinator)

    def __call__(self, time_step: dm_env.TimeStep) -> np.ndarray:
        percept = percept_from_observation(time_step.observation)
        return self.agent.command(self.agent.act(percept))


class _Suite(Mapping):
    """(domain, task) -> the task's environment factory (dm_control's ``SUITE``), read live
    from the registry: ``SUITE[("odin", "follow")](random=0)``."""

    def __getitem__(self, key: tuple[str, str]) -> Callable[..., control.Environment]:
        return functools.partial(make_task_environment, TASKS[key])

    def __iter__(self) -> Iterator[tuple[str, str]]:
        return iter(TASKS)

    def __len__(self) -> int:
        return len(TASKS)


SUITE: Mapping[tuple[str, str], Callable[..., control.Environment]] = _Suite()
ALL_TASKS = tuple(key for key, spec in TASKS.items() if spec.listed)
TASKS_BY_DOMAIN = {
    domain: tuple(name for d, name in ALL_TASKS if d == domain)
    for domain in dict.fromkeys(d for d, _ in ALL_TASKS)
}
#: dm_control's benchmarking set requires rewards in [0, 1]; ours are Table II's critic.
BENCHMARKING: tuple = ()
#: Tasks that colour their materials by the reward when ``visualize_reward`` is set (``Follow``).
REWARD_VIZ: tuple = ALL_TASKS


def load(
    domain_name: str,
    task_name: str,
    task_kwargs: dict | None = None,
    environment_kwargs: dict | None = None,
    visualize_reward: bool = False,
    faults: Faults | None = None,
) -> control.Environment:
    """dm_control's loader: ``load("odin", "follow", task_kwargs={"random": 0},
    environment_kwargs={"flat_observation": True})``. ``task_kwargs`` go to
    ``make_task_environment`` (``random``, ``config``, ``time_limit``, ``seed``, and the task
    class's own, e.g. ``path`` or ``own_velocity``), ``environment_kwargs`` to
    ``control.Environment``; ``faults`` are added to the task's settings. Every argument is
    checked before anything is built: a wrong type raises a ``TypeError``
    (``odin_mj.sim.limits.WrongType``: a str "5" where an integer is expected, a float 2.7, a
    bool where a number is; nothing is coerced), a bad value (NaN, an infinity where one
    means nothing, a negative seed) a ``ValueError`` (``make_task_environment``)."""
    for name, value in (("domain_name", domain_name), ("task_name", task_name)):
        if not isinstance(value, str):
            raise WrongType(f"{name} must be a str, got {type(value).__name__} {value!r}")
    for name, value in (("task_kwargs", task_kwargs), ("environment_kwargs", environment_kwargs)):
        if value is not None and not isinstance(value, Mapping):
            raise WrongType(f"{name} must be a dict, got {type(value).__name__}")
    check_bool("visualize_reward", visualize_reward)
    spec = task_spec(domain_name, task_name)
    env = make_task_environment(
        spec, faults=faults, environment_kwargs=environment_kwargs, **dict(task_kwargs or {})
    )
    env.task.visualize_reward = visualize_reward
    return env
