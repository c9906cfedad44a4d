"""The behavior-based controller (Fig. 6): behaviors in priority order and a coordinator.

``BehaviorAgent([obstacle_avoidance, target_following], "hybrid")`` answers each period's
percept with every behavior's response and the coordinated one; ``command`` turns the
coordinated response into the normalised velocity set-point, and ``learn`` updates every
behavior off-policy from the command that was applied. ``load_agent`` builds one from a
folder of learnt weights (default: the shipped ones, ``WEIGHTS_DIR``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from odin_mj.behavior import behaviors as _behaviors  # noqa: F401 (registers the two behaviors)
from odin_mj.behavior import reacquire as _reacquire  # noqa: F401 (registers reacquire-target)
from odin_mj.behavior.base import Behavior, behavior_class
from odin_mj.behavior.coordination import (
    COORDINATORS,
    BehaviorResponse,
    make_coordinator,
    split_spec,
)
from odin_mj.learning.checkpoint import WeightsError
from odin_mj.sim.files import FileRejected, check_regular

#: The shipped learnt weights (odin_mj/weights/), loaded by default.
WEIGHTS_DIR = Path(__file__).resolve().parents[1] / "weights"
#: The mission's behaviors, highest priority first (Fig. 6), and below them the designed
#: re-acquisition of a lost target (odin_mj.behavior.reacquire; active only while the target
#: is unseen: on the benchmark's blackout runs it kept every path >= 95 % in view).
MISSION_BEHAVIORS = ("obstacle-avoidance", "target-following", "reacquire-target")


def learnt_behaviors(names: Sequence[str] = MISSION_BEHAVIORS) -> tuple[str, ...]:
    """Those of ``names`` that have learnt weights (the ones training trains)."""
    return tuple(n for n in names if behavior_class(n).learnt)


#: How a coordinated response becomes the set-point: "scaled" (v x a) or "velocity" (v).
COMMAND_RULES = ("scaled", "velocity")


@dataclass
class AgentStep:
    """One period's decision: every behavior's response (by name, priority order) and the
    coordinated one."""

    responses: dict[str, BehaviorResponse]
    command: BehaviorResponse


class BehaviorAgent:
    """Behaviors in priority order (highest first), merged by a coordinator."""

    def __init__(
        self,
        behaviors: Sequence[Behavior],
        coordinator: str = "hybrid",
        velocity_input: str = "water",
        command_rule: str = "scaled",
    ) -> None:
        """``velocity_input``: the target-speed input the target-following weights were
        trained on (``PerceptionConfig.velocity_input``); the perception that feeds this agent
        must use the same. ``command_rule``: see ``command``."""
        if coordinator not in COORDINATORS:
            raise ValueError(
                f"unknown coordinator {coordinator!r}; choose from {sorted(COORDINATORS)}"
            )
        if command_rule not in COMMAND_RULES:
            raise ValueError(f"command_rule must be one of {COMMAND_RULES}, got {command_rule!r}")
        names = [b.name for b in behaviors]
        if len(set(names)) != len(names) or not names:
            raise ValueError(f"behaviors must be distinct and at least one, got {names}")
        self.behaviors = list(behaviors)
        self.coordinator_name = coordinator
        self.coordinator = COORDINATORS[coordinator]()
        self.velocity_input = velocity_input
        self.command_rule = command_rule

    def behavior(self, name: str) -> Behavior:
        """The agent's behavior called ``name``."""
        for b in self.behaviors:
            if b.name == name:
                return b
        raise KeyError(name)

    def act(self, percept: Any, explore: bool = False) -> AgentStep:
        """Every behavior's response to one percept and the coordinated response."""
        responses = {b.name: b.respond(percept, explore) for b in self.behaviors}
        return AgentStep(responses, self.coordinator.coordinate(list(responses.values())))

    def command(self, step: AgentStep) -> np.ndarray:
        """The velocity set-point (normalised, body frame) of a decision.

        "scaled" (default): the coordinated velocity times the coordinated activation (the
        paper is silent): a partly active response moves the vehicle partly, as in training,
        where the command is the behavior's v x a. Measured alternative ("velocity", the
        unscaled v): the hybrid lost the target more often when obstacle avoidance alone was
        active (compare, 3 seeds: visible 0.74 against 1.00).
        """
        if self.command_rule == "velocity":
            return np.array(step.command.velocity, dtype=float)
        return step.command.velocity * step.command.activation

    def learn(self, prev: Any, applied: np.ndarray, new: Any) -> None:
        """Off-policy updates of every behavior from the command actually applied."""
        for b in self.behaviors:
            b.learn(prev, applied, new)


def load_agent(
    weights_dir: str | Path = WEIGHTS_DIR,
    coordinator: str = "hybrid",
    behaviors: Sequence[str] = MISSION_BEHAVIORS,
) -> BehaviorAgent:
    """The behaviors named in ``behaviors``, in priority order: the learnt ones from
    ``weights_dir`` (each from its ``weights_file``; ``WeightsError`` names a missing or bad
    file), the designed ones (class attribute ``learnt = False``, e.g. "reacquire-target")
    constructed directly.

    ``coordinator``: a ``COORDINATORS`` name, optionally with switches, ``NAME:opt:opt...``
    (what ``odin-mj benchmark`` measures), each ``opt`` one of

    - ``field=value``: a field of the coordinator (``make_coordinator``), e.g. ``per_axis=0``;
    - ``command=scaled`` or ``command=velocity``: the command rule (``BehaviorAgent.command``);
    - ``+BEHAVIOR``: add a behavior below the others; ``-BEHAVIOR``: leave one out.

    E.g. ``"hybrid:+reacquire-target:command=velocity"``. The agent's ``coordinator_name`` is
    the whole spec.
    """
    name, options = split_spec(coordinator)
    names, command_rule, fields = list(behaviors), "scaled", []
    for option in options:
        if option[0] in "+-":
            if option[0] == "+" and option[1:] not in names:
                behavior_class(option[1:])  # ValueError names the known behaviors
                names.append(option[1:])
            elif option[0] == "-" and option[1:] in names:
                names.remove(option[1:])
            else:
                raise ValueError(f"{coordinator}: {option!r}: behaviors are {names}")
        elif option.startswith("command="):
            command_rule = option.partition("=")[2]
        else:
            fields.append(option)
    merger = make_coordinator(name, fields)  # ValueError on an unknown name or field
    weights_dir = Path(weights_dir)
    if not weights_dir.is_dir():
        raise WeightsError(f"weights folder not found: {weights_dir}")
    loaded: list[Behavior | None] = []
    velocity_input = "water"
    for behavior_name in names:
        cls = behavior_class(behavior_name)
        if not cls.learnt:
            loaded.append(None)  # built below, once the perception's velocity input is known
            continue
        behavior, meta = _load_mission_weights(cls, weights_dir / cls.weights_file)
        if behavior_name == "target-following":
            # The target-speed input the weights were trained on (training's
            # --velocity-input, recorded by training/ship_weights.py; "water" if absent).
            velocity_input = str(meta.get("velocity_input", "water"))
        loaded.append(behavior)
    for i, behavior_name in enumerate(names):
        if loaded[i] is None:
            cls = behavior_class(behavior_name)
            loaded[i] = cls(velocity_input=velocity_input) if _takes_velocity_input(cls) else cls()
    agent = BehaviorAgent(loaded, name, velocity_input, command_rule)
    agent.coordinator, agent.coordinator_name = merger, coordinator
    return agent


#: The largest weights file the mission loads, bytes (64 MiB). The shipped files are 125 and
#: 131 KiB (no replay); a trial folder of `odin-mj train mission`, replay databases included,
#: about 2.2 MB at the presets' replay_size of 10,000. Checked before the file is read.
MAX_WEIGHTS_BYTES = 64 * 1024**2


def _load_mission_weights(cls: type[Behavior], path: Path) -> tuple[Behavior, dict]:
    """``cls.load(path)`` once the file is a regular one of at most ``MAX_WEIGHTS_BYTES``,
    then refused unless the behavior learnt all three DOFs (the mission moves along x, y, z;
    a one-DOF training checkpoint holds the others at 0). ``WeightsError`` names the fault."""
    try:
        check_regular(path, MAX_WEIGHTS_BYTES, "weights file")
    except FileNotFoundError:
        raise WeightsError(f"{path}: checkpoint file not found") from None
    except FileRejected as exc:
        raise WeightsError(str(exc)) from None
    behavior, meta = cls.load(path)
    dofs = tuple(getattr(behavior, "dofs", (0, 1, 2)))
    if dofs != (0, 1, 2):
        held = ", ".join("xyz"[d] for d in dofs)
        n_state = getattr(behavior, "n_state", "?")
        raise WeightsError(
            f"{path}: {cls.name} weights of DOF {held} only (a training checkpoint of "
            f"`odin-mj train {cls.name} --dof`, {n_state} state inputs per DOF); the mission "
            "needs weights of all three DOFs x, y, z: the shipped ones, or a trial of "
            "`odin-mj train mission`"
        )
    if not isinstance(meta, dict):
        raise WeightsError(f"{path}: its metadata is not a dict")
    return behavior, meta


def _takes_velocity_input(cls: type[Behavior]) -> bool:
    import inspect

    return "velocity_input" in inspect.signature(cls.__init__).parameters


class SoloAgent:
    """One behavior trained alone, as in the paper (section V): its response is applied as
    ``Behavior.solo_command`` gives it, and it learns from every period."""

    def __init__(self, behavior: Behavior) -> None:
        self.behavior = behavior
        self.behaviors = [behavior]

    def act(self, percept: Any, explore: bool = False) -> BehaviorResponse:
        return self.behavior.respond(percept, explore)

    def command(self, response: BehaviorResponse) -> np.ndarray:
        return self.behavior.solo_command(response)

    def learn(self, prev: Any, applied: np.ndarray, new: Any) -> None:
        self.behavior.learn(prev, applied, new)
