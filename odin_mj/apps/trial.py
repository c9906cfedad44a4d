"""The trial spec: one frozen dataclass, ``TrainConfig``, says everything a training trial is.

``odin-mj train`` (odin_mj.apps.train), ``train mission`` (odin_mj.apps.train_mission),
``odin-mj sweep`` (odin_mj.apps.sweep) and both trial backends (odin_mj.apps.backends) take it;
this module also resolves what the spec implies (the learner's ``NQLConfig`` with its presets
and overrides, the training task's ``MissionConfig``), seeds the trials and episodes, and tells
whether a folder's run may be resumed as a spec.

A spec's ``fingerprint`` is the SHA-256 of a canonical JSON (sorted keys, no spaces) of what a
resume must not change: every field but ``trials`` and ``episodes`` (a run may grow by both),
the learner preset resolved (None: the behavior's default) and its overrides resolved (those
the preset gets: the given ones and the own-velocity input's range, per learnt behavior for a
mission). A preset's own values are the checkpoint's to check (its learner ``NQLConfig``,
compared in full on loading), so a new NQLConfig field leaves every fingerprint as it was.
``spec.json`` (the spec, its fingerprint and what it hashes) is written beside a run's
convergence.json and beside every trial's checkpoint; a resume compares fingerprints and names
the fields that differ. A run folder written before spec.json existed is compared through its
convergence.json's ``train_config``, as it always was.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from odin_mj.apps.mission_paths import check_mission_path
from odin_mj.apps.outputs import atomic_write_json
from odin_mj.behavior.agent import learnt_behaviors
from odin_mj.behavior.base import BEHAVIORS, behavior_class
from odin_mj.behavior.coordination import COORDINATORS
from odin_mj.learning.config import NQLConfig, json_fields
from odin_mj.learning.presets import LEARNER_PRESETS, default_learner, learner_config
from odin_mj.perception.pipeline import PerceptionConfig
from odin_mj.perception.tracker import TrackerConfig
from odin_mj.sim.control import MAX_SPEED_MPS, ControllerConfig
from odin_mj.sim.files import MAX_CONVERGENCE_BYTES, MAX_SPEC_BYTES, FileRejected, read_json
from odin_mj.tasks.mission import MissionConfig

DOFS = {"x": (0,), "y": (1,), "z": (2,), "all": (0, 1, 2)}
#: Learner presets (odin_mj.learning.presets), the CLI's --learner choices.
LEARNERS = tuple(LEARNER_PRESETS)
#: ``odin-mj train mission``: every behavior and DOF at once (odin_mj.apps.train_mission).
MISSION = "mission"
#: What ``odin-mj train`` can train: each registered learnt behavior alone, or the mission.
TRAINABLE = (*sorted(name for name, cls in BEHAVIORS.items() if cls.learnt), MISSION)
#: TrainConfig fields a run may grow when it is resumed: more trials (each its own seed, as if
#: the run had asked for them at first) and more episodes (each trial goes on from its last).
GROWABLE_FIELDS = ("trials", "episodes")
#: The spec file of a run folder (beside convergence.json) and of a mission trial's folder; a
#: single behavior's trial writes ``trial_KK.spec.json`` beside its ``trial_KK.ckpt``.
SPEC_FILE = "spec.json"


@dataclass(frozen=True)
class TrainConfig:
    """One training run (a set of trials): the trial spec."""

    behavior: str = "target-following"
    """Which behavior learns: target-following (Table II) or obstacle-avoidance (Table I)."""
    dof: str = "x"
    """DOF that learns: x, y, z or all."""
    trials: int = 13
    """Independent learning trials (Fig. 11: 13)."""
    episodes: int = 10
    """Episodes per trial (Fig. 11: 10)."""
    iterations: int = 1000
    """Behavior periods (1 s) per episode (Fig. 11: 1000)."""
    seed: int = 0
    """Base seed; trial k uses the seed sequence (seed, k)."""
    learner: str | None = None
    """Learner preset (odin_mj.learning.presets): e.g. 'paper' (Tables I-II exactly),
    'sonql-gap' (SONQL on 32-32 hidden layers with advantage learning 0.95) or 'sonql-sat'
    (Table II's 4-2 network, SGD, a replayed database and a penalty on saturated units).
    None: the behavior's default (``presets.DEFAULT_LEARNERS``: 'sonql-sat' for target
    following, 'sonql-gap' for obstacle avoidance and the mission), resolved here so a run's
    config always names its learner."""
    ground_truth: bool = False
    """Target position from the simulator instead of the camera."""
    replace_every: int = 0
    """Exploration schedule: every this many iterations (and at each episode start) the vehicle
    is put back at rest with a random target error, uniform in +-`replace_offset_m` along the
    learning DOFs (obstacle avoidance: at a random place in the pool), so the learner meets the
    states a good policy never reaches. 0: off (Fig. 11 runs as the paper: start at the desired
    location, no re-placement)."""
    replace_offset_m: float = 2.5
    """Half-range of the random error of `replace_every` (m); 2.5 m keeps the target in view."""
    velocity_input: str = "water"
    """Table II's target-speed input: "water" (the target's velocity through the water, as the
    mission uses) or "relative" (its velocity relative to the vehicle); see PerceptionConfig."""
    own_velocity_input: bool = True
    """Target following only: a third learner input per DOF, the vehicle's own body velocity
    as the navigation measures it (not in Table II; see TargetFollowingBehavior). With the
    vehicle lagging its set-point by about one period, Table II's (x_t, v_t) does not say where
    the vehicle is going, so the learner's state is not Markov without it (on by default;
    off with Table II's two inputs). Ignored for obstacle avoidance."""
    saturated_reset: bool = True
    """Target following: a target error at the end of Table II's range (3 m) for the 10
    periods of the lost-target rule also re-places the vehicle (MissionConfig's
    saturated_counts_as_lost): the learner cannot tell 8 m from 20 m there, and with the
    own-velocity input an early policy that backs away kept trials there for whole episodes.
    Off: only a target the camera does not see does. Ignored for obstacle avoidance."""
    coordinator: str = "hybrid"
    """``train mission`` only: the coordinator in the loop (odin_mj.behavior.coordination)."""
    mission_path: str = "default"
    """``train mission`` only: the target's path (a shipped name or a CSV), ``random`` (a new
    generated path every episode, of generator seed `path_seed`), or a comma-separated list of
    these cycled episode by episode whose items may also be ``train-x``, ``train-y``,
    ``train-z`` (odin_mj.apps.mission_paths)."""
    path_seed: int | None = None
    """``train mission`` only: the path generator's seed of `mission_path`'s ``random`` items
    (odin_mj.tasks.pathgen; not 1 or 2026, the benchmark's tuning and reporting sets). None
    when no item is ``random``."""
    tracker_overrides: dict = dataclasses.field(default_factory=dict)
    """TrackerConfig fields (the alpha-beta filter of Table II's speed input) replaced for this
    run, e.g. {"alpha": 0.8, "beta": 0.4}: perception ablations as data."""
    control_overrides: dict = dataclasses.field(default_factory=dict)
    """ControllerConfig fields (the low-level velocity controller) replaced for this run, e.g.
    {"reference_tau_s": 0.4}."""
    learner_overrides: dict = dataclasses.field(default_factory=dict)
    """NQLConfig fields replaced on top of the `learner` preset, JSON values (lists for tuples),
    e.g. {"replay_priority": 0.0, "hidden": [64, 64]}: simulator ablations without new presets."""

    def __post_init__(self) -> None:
        if self.behavior not in TRAINABLE:
            raise ValueError(f"behavior must be one of {TRAINABLE}, got {self.behavior!r}")
        if self.learner is None:
            object.__setattr__(self, "learner", default_learner(self.behavior))
        if self.behavior == MISSION:
            if self.dof != "all":
                raise ValueError("train mission learns every DOF: use --dof all")
            # A bad path fails here, before any work.
            check_mission_path(self.mission_path, self.path_seed)
        elif self.path_seed is not None:
            raise ValueError("--path-seed is for train mission's random paths")
        if self.coordinator not in COORDINATORS:
            raise ValueError(
                f"coordinator must be one of {tuple(COORDINATORS)}, got {self.coordinator!r}"
            )
        if self.dof not in DOFS:
            raise ValueError(f"dof must be one of {tuple(DOFS)}, got {self.dof!r}")
        if self.learner not in LEARNERS:
            raise ValueError(f"learner must be one of {LEARNERS}, got {self.learner!r}")
        for name in ("trials", "episodes", "iterations"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1")
        if self.seed < 0 or self.replace_every < 0:
            raise ValueError(
                f"seed and replace_every must be >= 0, got {self.seed}, {self.replace_every}"
            )
        if not 0.0 <= self.replace_offset_m < float("inf"):
            raise ValueError(
                f"replace_offset_m must be finite and >= 0, got {self.replace_offset_m}"
            )
        nql = nql_config(self)  # unknown or invalid learner overrides fail here, before any work
        if not isinstance(nql, dict) and nql.network_per == "behavior" and self.dof != "all":
            raise ValueError(
                "network_per=behavior learns the behavior's three DOFs with one network: "
                "use --dof all"
            )
        make_training_config(self)  # and unknown tracker or controller fields

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def fingerprinted(self) -> dict[str, Any]:
        """What the fingerprint hashes: what a resume must not change (module docstring), the
        learner's overrides resolved (``resolved_overrides``)."""
        fields = self.to_dict()
        for name in GROWABLE_FIELDS:
            del fields[name]
        fields["learner_overrides"] = resolved_overrides(self)
        return fields

    @property
    def fingerprint(self) -> str:
        """Hex SHA-256 of ``fingerprinted()`` as canonical JSON: equal for two specs exactly
        when a run of one may be resumed as the other (``trials`` and ``episodes`` aside)."""
        return _digest(self.fingerprinted())

    @property
    def _task_behavior(self):  # noqa: ANN202
        # The behavior whose training rules the task follows (train mission: target following).
        return behavior_class("target-following" if self.behavior == MISSION else self.behavior)

    @property
    def uses_own_velocity(self) -> bool:
        """Whether the behavior learns with the vehicle's own velocity as an input."""
        return self._task_behavior.accepts_own_velocity and self.own_velocity_input

    @property
    def uses_saturated_reset(self) -> bool:
        """Whether a saturated target error counts as lost for the reset rule."""
        return "lost_reset_periods" in self._task_behavior.training_settings and (
            self.saturated_reset
        )


def _digest(content: dict[str, Any]) -> str:
    # Canonical: sorted keys, no whitespace; tuples and lists are both JSON lists.
    text = json.dumps(content, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def _alone(cfg: TrainConfig, behavior: str) -> TrainConfig:
    # One behavior of a mission run, as if trained alone on every DOF.
    return dataclasses.replace(cfg, behavior=behavior, dof="all", path_seed=None)


def nql_config_for(cfg: TrainConfig, behavior: str) -> NQLConfig:
    """The learner of ``behavior`` in the run ``cfg`` (its Table preset, cfg's preset and
    overrides, the own-velocity input where the behavior takes it)."""
    return nql_config(_alone(cfg, behavior))


def nql_config(cfg: TrainConfig):  # noqa: ANN201
    """The learner ``cfg`` trains: its behavior's ``NQLConfig`` (the preset, the overrides, the
    own-velocity input), or for ``train mission`` {behavior: NQLConfig dict} of every learnt
    behavior. ValueError for an unknown or invalid override."""
    if cfg.behavior == MISSION:
        return {name: nql_config_for(cfg, name).to_dict() for name in learnt_behaviors()}
    preset = behavior_class(cfg.behavior).preset
    return learner_config(cfg.learner, preset, **resolved_overrides(cfg))


def resolved_overrides(cfg: TrainConfig) -> dict[str, Any]:
    """The NQLConfig fields ``cfg``'s learner preset gets replaced: the learner overrides (JSON
    lists as tuples) and, where the behavior learns with it, the own-velocity input's range; a
    mission's: {behavior: those} of every learnt behavior. ValueError for an unknown or removed
    field (``config.json_fields``; the values are checked where ``nql_config`` makes the
    NQLConfig)."""
    if cfg.behavior == MISSION:
        return {name: resolved_overrides(_alone(cfg, name)) for name in learnt_behaviors()}
    overrides = json_fields(cfg.learner_overrides)
    if cfg.uses_own_velocity and "input_range" not in overrides:
        overrides["input_range"] = (*NQLConfig().input_range, MAX_SPEED_MPS)
    return overrides


def make_training_config(cfg: TrainConfig) -> MissionConfig:
    """The ``MissionConfig`` of the behavior's training task (written into convergence.json)."""
    kinds = (("tracker_overrides", TrackerConfig), ("control_overrides", ControllerConfig))
    for name, kind in kinds:
        known = {f.name for f in dataclasses.fields(kind)}
        unknown = sorted(set(getattr(cfg, name)) - known)
        if unknown:
            raise ValueError(f"unknown {name} {unknown}; {kind.__name__} fields: {sorted(known)}")
    dofs = DOFS[cfg.dof]
    cls = cfg._task_behavior
    settings = dict(cls.training_settings)
    if "lost_reset_periods" in settings:
        settings["saturated_counts_as_lost"] = cfg.uses_saturated_reset
    mcfg = MissionConfig(
        control=dataclasses.replace(ControllerConfig(), **cfg.control_overrides),
        perception=PerceptionConfig(
            ground_truth=cfg.ground_truth,
            velocity_input=cfg.velocity_input,
            tracker=dataclasses.replace(TrackerConfig(), **cfg.tracker_overrides),
        ),
        replace_every=cfg.replace_every,
        replace_offset_m=cfg.replace_offset_m,
        replace_dofs=dofs,
        reward_dofs=dofs,
        **settings,
    )
    return mcfg


def seed_of_trial(cfg: TrainConfig, trial: int) -> int:
    """Trial ``trial``'s seed: from the seed sequence (cfg.seed, trial) alone, so a trial is
    the same on any backend, in any order, and when a run grows by trials."""
    return int(np.random.SeedSequence([cfg.seed, trial]).generate_state(1)[0])


def episode_rng(trial_seed: int, episode: int) -> np.random.Generator:
    """The generator of one episode's start (``seed_episode``), from the trial's seed and the
    episode's index alone: a resumed trial draws what an uninterrupted one would."""
    return np.random.default_rng(np.random.SeedSequence([trial_seed, 7, episode]))


def spec_record(cfg: TrainConfig) -> dict[str, Any]:
    """spec.json's content: the fingerprint, the spec and what the fingerprint hashes (so that a
    refused resume can name the fields that differ)."""
    fields = cfg.fingerprinted()
    return {"fingerprint": _digest(fields), "spec": cfg.to_dict(), "fingerprinted": fields}


def write_spec(path: Path, cfg: TrainConfig) -> None:
    """``spec_record(cfg)`` into ``path``, atomically."""
    atomic_write_json(path, spec_record(cfg), indent=1)


def read_spec(path: Path) -> dict[str, Any] | None:
    """A spec.json's content, or None where there is none; ValueError for one that is not a
    spec file (a run must not be resumed on a guess)."""
    if not path.exists():
        return None
    try:  # a regular file of at most MAX_SPEC_BYTES, a JSON object (odin_mj.sim.files)
        record = read_json(path, MAX_SPEC_BYTES, "spec file")
    except (FileNotFoundError, FileRejected) as exc:  # the message names the file
        raise ValueError(f"not a readable spec file: {exc}") from None
    if not all(
        isinstance(record.get(k), t)
        for k, t in (("fingerprint", str), ("spec", dict), ("fingerprinted", dict))
    ) or not all(isinstance(record["spec"].get(k), int) for k in GROWABLE_FIELDS):
        raise ValueError(f"{path}: not a spec file (fingerprint, spec, fingerprinted)")
    return record


_ABSENT = object()


def _flat(tree: Any, prefix: str = "") -> dict[str, Any]:
    if not isinstance(tree, dict):
        return {prefix: tree}
    out: dict[str, Any] = {}
    for k, v in tree.items():
        out.update(_flat(v, f"{prefix}{k}."))
    return {k.removesuffix("."): v for k, v in out.items()}


def differing_fields(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """'field: old -> new' for every (dotted, nested) field whose JSON value differs; a field
    only one side has shows 'absent' on the other."""
    a, b = _flat(json.loads(json.dumps(old))), _flat(json.loads(json.dumps(new)))
    return [
        f"{k}: {json.dumps(a[k]) if k in a else 'absent'} -> "
        f"{json.dumps(b[k]) if k in b else 'absent'}"
        for k in sorted(a.keys() | b.keys())
        if a.get(k, _ABSENT) != b.get(k, _ABSENT)
    ]


def spec_conflict(record: dict[str, Any], cfg: TrainConfig) -> str | None:
    """Why the checkpoint or run of spec file content ``record`` may not be resumed as ``cfg``
    (the fields whose values differ), or None where the fingerprints are equal."""
    if record["fingerprint"] == cfg.fingerprint:
        return None
    changed = differing_fields(record["fingerprinted"], cfg.fingerprinted())
    return "; ".join(changed) or f"fingerprint {record['fingerprint']} -> {cfg.fingerprint}"


def _shrunk(old: dict[str, Any], cfg: TrainConfig) -> str | None:
    fewer = [
        f"{k}: {old[k]} -> {getattr(cfg, k)}" for k in GROWABLE_FIELDS if getattr(cfg, k) < old[k]
    ]
    return "; ".join(fewer) + " (fewer)" if fewer else None


def resume_conflict(folder: Path, cfg: TrainConfig) -> str | None:
    """Why the run in ``folder`` may not be resumed as ``cfg`` (the fields that differ, or a
    growable field asked to shrink), or None where it may (or where ``folder`` holds no run).
    Its spec.json decides; a folder written before spec.json existed is compared through its
    convergence.json's ``train_config``, fields added since then taking their defaults. The
    trial checkpoints' own spec files are compared too (``trial_conflict``), so a run that
    died before its run files were written still refuses another spec at the door."""
    record = read_spec(folder / SPEC_FILE)
    if record is not None:
        conflict = _shrunk(record["spec"], cfg) or spec_conflict(record, cfg)
    else:
        conflict = _convergence_conflict(folder, cfg)
    return conflict or trial_conflict(folder, cfg)


def _convergence_conflict(folder: Path, cfg: TrainConfig) -> str | None:
    conv_path = folder / "convergence.json"
    if not conv_path.exists():
        return None
    try:
        conv = read_json(conv_path, MAX_CONVERGENCE_BYTES, "convergence file")
    except (FileNotFoundError, FileRejected) as exc:  # the message names the file
        raise ValueError(f"not a readable run: {exc}") from None
    written = conv.get("train_config", {})
    old = {**TrainConfig().to_dict(), **(written if isinstance(written, dict) else {})}
    if not isinstance(written, dict) or not all(isinstance(old[k], int) for k in GROWABLE_FIELDS):
        raise ValueError(f"{conv_path}: not a readable run ('train_config' is not a spec)")
    new = cfg.to_dict()
    if shrunk := _shrunk(old, cfg):
        return shrunk
    changed = differing_fields(
        {k: v for k, v in old.items() if k not in GROWABLE_FIELDS},
        {k: v for k, v in new.items() if k not in GROWABLE_FIELDS},
    )
    return "; ".join(changed) or None


def trial_spec_files(folder: Path) -> list[Path]:
    """The spec files of the trial checkpoints in run folder ``folder``: a single behavior's
    ``trials/trial_KK.spec.json`` and a mission trial's ``trials/trial_KK/spec.json``."""
    trials = folder / "trials"
    single = [p for p in trials.glob("trial_*.spec.json") if p.name[6:-10].isdigit()]
    mission = [p for p in trials.glob(f"trial_*/{SPEC_FILE}") if p.parent.name[6:].isdigit()]
    return sorted(single + mission)


def trial_conflict(folder: Path, cfg: TrainConfig) -> str | None:
    """Why a trial checkpoint in run folder ``folder`` may not be resumed as ``cfg`` (its spec
    file's name and the fields that differ), or None. A trial is its spec's whatever the run's
    files say: a run killed before it wrote them, or a folder whose spec.json was removed."""
    for path in trial_spec_files(folder):
        record = read_spec(path)
        if record is not None and (conflict := spec_conflict(record, cfg)):
            return f"{path.relative_to(folder)}: {conflict}"
    return None
