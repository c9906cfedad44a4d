"""The one closed loop: behavior periods of a controller in a dm_control environment.

Every entry point steps the vehicle through ``run_periods``: ``odin-mj mission`` and
``compare``, ``odin-mj train`` (one behavior alone, learning), the dm_control suite's
``BehaviorController`` (the user's own ``env.step`` loop), the Gymnasium environment and the
SB3 scripts (``env.step`` of the same environment). One period is:

    percept -> controller.act -> controller.command -> env.step (set-point -> velocity
    controller -> MuJoCo -> sensing -> reward) -> controller.learn(prev, command, new) -> hooks

The environment is ``dm_control.rl.control.Environment`` over ``VehiclePhysics`` (whose ``step``
runs the low-level loop, ``Vehicle.advance``) and a registered task (``odin_mj.tasks.registry``),
made by ``make_task_environment``. The loop reads the percept through the task's public ``percept``.
When a task's re-placement rule ends a dm_env episode (a LAST step), the next period starts after a
``reset`` at the new place: the period that ended there was a transition the vehicle made, the jump
is none, so nothing is learnt or scored across it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import dm_env
import numpy as np
from dm_control.rl import control

from odin_mj.tasks.environment import make_task_environment
from odin_mj.tasks.faults import Faults
from odin_mj.tasks.mission import MissionConfig, OdinTask

__all__ = ["Controller", "Period", "make_environment", "run_periods"]


class Controller(Protocol):
    """What the loop drives: ``BehaviorAgent`` (coordinated behaviors) or ``SoloAgent`` (one
    behavior trained alone)."""

    def act(self, percept: Any, explore: bool = False) -> Any: ...

    def command(self, decision: Any) -> np.ndarray: ...

    def learn(self, prev: Any, applied: np.ndarray, new: Any) -> None: ...


@dataclass(frozen=True)
class Period:
    """One behavior period as the hooks see it."""

    index: int  #: 0-based count of periods since the loop began
    prev: Any  #: the percept the decision was made on
    decision: Any  #: the controller's decision (e.g. an ``AgentStep``)
    command: np.ndarray  #: the normalised velocity applied during the period
    new: Any  #: the percept at the end of the period (before any re-placement)
    time_step: dm_env.TimeStep  #: what the environment returned


def make_environment(
    config: MissionConfig,
    task: str = "follow",
    seed: int = 0,
    time_limit: float = float("inf"),
    random: int | np.random.RandomState | None = None,
    faults: Faults | None = None,
    **task_kwargs: Any,
) -> control.Environment:
    """A dm_control environment of one behavior period per step over a new physics: the
    registered task ``odin/<task>`` ("follow", "follow_x" or "avoid", ``odin_mj.tasks.registry``)
    with ``config`` and ``faults`` added to it (``MissionConfig.with_faults``).

    ``seed`` seeds the perception's noise (and a current); ``random`` the task's draws;
    ``task_kwargs`` go to the task (e.g. ``path``, ``path_time0``).
    """
    return make_task_environment(
        ("odin", task),
        config,
        faults=faults,
        seed=seed,
        random=random,
        time_limit=time_limit,
        **task_kwargs,
    )


def run_periods(
    env: control.Environment,
    controller: Controller,
    periods: int,
    explore: bool = False,
    learn: bool = False,
    on_period: Callable[[Period], None] | None = None,
) -> float:
    """Run ``periods`` behavior periods from a fresh start; return the sum of the rewards.

    ``explore``: the controller's epsilon-greedy actions; ``learn``: its off-policy updates
    after every period; ``on_period``: a hook called with each ``Period`` (logging, video).
    """
    if periods < 1:
        raise ValueError(f"periods must be >= 1, got {periods}")
    task: OdinTask = env.task
    task.request_fresh_start()
    time_step = env.reset()
    total = 0.0
    for i in range(periods):
        if time_step.last():
            time_step = env.reset()  # a re-placement: no period passes
        prev = task.percept
        decision = controller.act(prev, explore)
        command = controller.command(decision)
        time_step = env.step(command)
        new = task.percept
        if learn:
            controller.learn(prev, command, new)
        total += float(time_step.reward)
        if on_period is not None:
            on_period(Period(i, prev, decision, command, new, time_step))
    return total
