"""Training the behaviors in the simulator, each alone as in the paper (section V, Fig. 11).

A *trial* is one learner trained from scratch for `episodes` episodes of `iterations` behavior
periods (1 s each) with the camera detector and the sonars in the loop. Trials run in parallel
processes, each seeded and deterministic. After every episode a trial writes an atomic
checkpoint (weights, optimiser, replay database, RNG and the rewards so far), so an interrupted
run resumes from its last finished episode and finished trials are never redone.

Choices where the paper is silent (also in the note of the run's convergence.json):
- Every episode starts from the neutral keyframe with the vehicle 5 m behind the target, at a
  start time along the target's path drawn from the trial's seed.
- Training one DOF of target following uses a target that moves along that DOF only (speed
  between 0 and 0.2 m/s), with the other DOFs held at zero; `--dof all` learns the three DOFs
  together on the default 3-D path.
- A lost target (not seen for 10 periods) puts the vehicle back 5 m behind it; while the target
  is unseen the critic scores -1 on every DOF and no update is made (there is no state). With
  ``saturated_reset`` a target seen only at the end of Table II's error range (3 m) counts as
  lost for this rule.
- A re-placement (this rule, the exploration schedule, an obstacle-avoidance restart) ends the
  transition: the period that triggers it is learnt and scored with the percept the vehicle
  reached, and the next period starts from the new place; the jump itself is never learnt
  from or scored (``odin_mj.tasks.mission``: a re-placement ends the dm_env episode).
- Obstacle avoidance starts each episode at a random place in the pool, and restarts at another
  one after 5 periods pinned against a wall (every action scores -1 there).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from odin_mj.apps.outputs import atomic_write_json
from odin_mj.behavior.agent import SoloAgent, learnt_behaviors
from odin_mj.behavior.base import BEHAVIORS, behavior_class
from odin_mj.behavior.coordination import COORDINATORS
from odin_mj.learning.presets import LEARNER_PRESETS, default_learner, learner_config

if TYPE_CHECKING:
    from odin_mj.apps.backends import TrialBackend

DOFS = {"x": (0,), "y": (1,), "z": (2,), "all": (0, 1, 2)}
#: Learner presets (odin_mj.learning.presets), the CLI's --learner choices.
LEARNERS = tuple(LEARNER_PRESETS)
#: ``odin-mj train mission``: every behavior and DOF at once (odin_mj.apps.train_mission).
MISSION = "mission"
#: What ``odin-mj train`` can train: each registered learnt behavior alone, or the mission.
TRAINABLE = (*sorted(name for name, cls in BEHAVIORS.items() if cls.learnt), MISSION)


@dataclass(frozen=True)
class TrainConfig:
    """One training run (a set of trials)."""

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
    ``train-z`` (odin_mj.apps.train_mission)."""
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
            from odin_mj.apps.train_mission import check_mission_path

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
        nql = _nql_config(self)  # unknown or invalid learner overrides fail here, before any work
        if not isinstance(nql, dict) and nql.network_per == "behavior" and self.dof != "all":
            raise ValueError(
                "network_per=behavior learns the behavior's three DOFs with one network: "
                "use --dof all"
            )
        make_training_config(self)  # and unknown tracker or controller fields

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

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


def nql_config_for(cfg: TrainConfig, behavior: str):
    """The learner of ``behavior`` in the run ``cfg`` (its Table preset, cfg's preset and
    overrides, the own-velocity input where the behavior takes it)."""
    one = dataclasses.replace(cfg, behavior=behavior, dof="all", path_seed=None)  # mission's only
    return _nql_config(one)


def _nql_config(cfg: TrainConfig):
    if cfg.behavior == MISSION:
        return {name: nql_config_for(cfg, name).to_dict() for name in learnt_behaviors()}
    from odin_mj.learning.learner import NQLConfig

    preset = behavior_class(cfg.behavior).preset
    fields = {f.name for f in dataclasses.fields(NQLConfig)}
    unknown = sorted(set(cfg.learner_overrides) - fields)
    if unknown:
        raise ValueError(f"unknown learner overrides {unknown}; NQLConfig fields: {sorted(fields)}")
    _check_learner_overrides(cfg.learner_overrides, NQLConfig)
    overrides = {
        k: tuple(v) if isinstance(v, list) else v for k, v in cfg.learner_overrides.items()
    }
    if cfg.uses_own_velocity and "input_range" not in overrides:
        from odin_mj.sim.control import MAX_SPEED_MPS

        overrides["input_range"] = (*NQLConfig().input_range, MAX_SPEED_MPS)
    return learner_config(cfg.learner, preset, **overrides)


#: Ranges NQLConfig leaves to its users (its own checks run after these): field -> (low, high,
#: whether low itself is allowed). The upper limits are sanity bounds: the replay database and
#: the networks are allocated at once, so `replay_size=1e12` must fail here, not in numpy.
_OVERRIDE_RANGES = {
    "alpha": (0.0, 10.0, False),
    "learning_rate": (0.0, 10.0, False),
    "init_preactivation": (0.0, 100.0, False),
    "init_range": (0.0, 100.0, False),
    "td_clip": (0.0, float("inf"), False),
    "target_tau": (0.0, 1.0, True),
    "target_period": (0, 10**9, True),
    "adam_betas": (0.0, 0.999999, True),  # 1 would divide by zero in Adam's bias correction
    "hidden": (1, 4096, True),
    "n_actions": (3, 1001, True),
    "replay_size": (0, 10_000_000, True),
    "replay_batch": (1, 100_000, True),
    "updates_per_step": (1, 1000, True),
}


def _check_learner_overrides(overrides: dict, nql_class) -> None:  # noqa: ANN001
    """`--learner-set` values: the JSON type each NQLConfig field's annotation asks for (bool,
    int, finite number, string, list of those; null where it allows None) and the ranges
    above; ValueError names the field. A TypeError deep in the learner would be a traceback."""
    import math

    kinds = {f.name: str(f.type) for f in dataclasses.fields(nql_class)}

    def scalar_ok(value, kind: str) -> bool:  # noqa: ANN001
        if kind == "bool":
            return isinstance(value, bool)
        if kind == "str":
            return isinstance(value, str)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return False
        if kind == "int":
            return isinstance(value, int)
        return math.isfinite(value)

    for name, value in overrides.items():
        kind = kinds[name].replace(" ", "")
        optional = kind.endswith("|None")
        kind = kind.removesuffix("|None")
        if value is None:
            if not optional:
                raise ValueError(f"learner setting {name} may not be null")
            continue
        if kind.startswith("tuple["):
            parts = kind[len("tuple[") : -1].split(",")
            element = parts[0]
            fixed = None if parts[-1] == "..." else len(parts)
            values = value if isinstance(value, (list, tuple)) else None
            if (
                values is None
                or not values
                or (fixed is not None and len(values) != fixed)
                or not all(scalar_ok(v, element) for v in values)
            ):
                size = "a non-empty list" if fixed is None else f"a list of {fixed}"
                raise ValueError(
                    f"learner setting {name} must be {size} of {element}s, got {value!r}"
                )
        elif not scalar_ok(value, kind):
            what = "a finite number" if kind == "float" else f"a JSON {kind}"
            raise ValueError(f"learner setting {name} must be {what}, got {value!r}")
        else:
            values = [value]
        if name in _OVERRIDE_RANGES:
            low, high, closed = _OVERRIDE_RANGES[name]
            for v in values:
                if not ((low <= v if closed else low < v) and v <= high):
                    bracket = "[" if closed else "("
                    raise ValueError(
                        f"learner setting {name} must lie in {bracket}{low:g}, {high:g}], "
                        f"got {value!r}"
                    )


def _trial_seed(cfg: TrainConfig, trial: int) -> int:
    return int(np.random.SeedSequence([cfg.seed, trial]).generate_state(1)[0])


def _episode_rng(seed: int, episode: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, 7, episode]))


def _new_behavior(cfg: TrainConfig, seed: int):
    return behavior_class(cfg.behavior)(_nql_config(cfg), seed, DOFS[cfg.dof])


def _load_behavior(cfg: TrainConfig, path: Path):
    return behavior_class(cfg.behavior).load(path, expected_config=_nql_config(cfg))


def run_episode(
    cfg: TrainConfig, env, behavior, rng: np.random.Generator, trace: list | None = None
) -> float:
    """One training episode of ``cfg.iterations`` periods through the one loop
    (``odin_mj.tasks.episode.run_periods``): the behavior alone, exploring and learning
    off-policy from each period it made; returns the accumulated reward (the environment's
    reward, the mean of the behavior's critic over the learning DOFs). ``trace`` collects
    Fig. 9's rows (period end, state, velocity, reward, action) of the first learning DOF."""
    from odin_mj.tasks.episode import run_periods

    env.task.seed_episode(rng)
    d = DOFS[cfg.dof][0]
    on_period = None
    if trace is not None:
        follow = behavior_class(cfg.behavior).training_task == "follow"

        def on_period(p) -> None:  # noqa: ANN001
            state = p.prev.target.error[d] if follow else p.prev.obstacle.centre[d]
            speed = p.prev.target.velocity[d] if follow else 0.0
            trace.append(
                [
                    (p.index + 1) * env.task.config.period_s,
                    float(state),
                    float(speed),
                    float(behavior.rewards(p.new)[d]),
                    float(p.command[d]),
                ]
            )

    return run_periods(
        env, SoloAgent(behavior), cfg.iterations, explore=True, learn=True, on_period=on_period
    )


def make_training_config(cfg: TrainConfig):
    """The ``MissionConfig`` of the behavior's training task (written into convergence.json)."""
    from odin_mj.perception.camera import TrackerConfig
    from odin_mj.perception.pipeline import PerceptionConfig
    from odin_mj.sim.control import ControllerConfig
    from odin_mj.tasks.mission import MissionConfig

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


def make_training_environment(cfg: TrainConfig, seed: int):
    """The behavior's training environment (camera and sonars in the loop), from its class:
    its ``training_task`` ("follow": the target on ``training_path(dof)``; "avoid": random
    places in the pool) and ``training_settings`` (target following: the lost-target, and
    with ``saturated_reset`` the saturated-error, re-placement)."""
    from odin_mj.tasks.episode import make_environment
    from odin_mj.tasks.paths import training_path

    mcfg = make_training_config(cfg)
    cls = behavior_class(cfg.behavior)
    if cls.training_task == "follow":
        return make_environment(mcfg, "follow", seed=seed, path=training_path(cfg.dof))
    return make_environment(mcfg, cls.training_task, seed=seed)


def run_trial(cfg: TrainConfig, trial: int, out: Path, progress=None) -> dict:  # noqa: ANN001
    """Train trial `trial`, resuming from its checkpoint; returns {"seed", "episode_rewards"}."""
    if cfg.behavior == MISSION:
        from odin_mj.apps.train_mission import run_mission_trial

        return run_mission_trial(cfg, trial, out, progress)
    seed = _trial_seed(cfg, trial)
    ckpt = out / "trials" / f"trial_{trial:02d}.ckpt"
    ckpt.parent.mkdir(parents=True, exist_ok=True)
    rewards: list[float] = []
    if ckpt.exists():
        behavior, meta = _load_behavior(cfg, ckpt)
        rewards = list(meta["episode_rewards"])
        if progress is not None:
            progress.put(len(rewards))
    else:
        behavior = _new_behavior(cfg, seed)
    if len(rewards) < cfg.episodes:
        env = make_training_environment(cfg, seed)
        try:
            for episode in range(len(rewards), cfg.episodes):
                trace = [] if trial == 0 else None
                r = run_episode(cfg, env, behavior, _episode_rng(seed, episode), trace)
                rewards.append(r)
                if trace is not None:
                    atomic_write_json(
                        out / "trials" / f"trace_{trial:02d}_ep{episode:02d}.json",
                        {"columns": ["t", "state", "velocity", "reward", "action"], "rows": trace},
                    )
                behavior.save(
                    ckpt,
                    {
                        "episode_rewards": rewards,
                        "trial": trial,
                        "reward_reached": r,
                        "train_config": cfg.to_dict(),
                    },
                )
                if progress is not None:
                    progress.put(1)
        finally:
            env.task.close()
    result = {"seed": seed, "episode_rewards": rewards}
    if behavior.config.recycle_period:  # how often the learners' units went dormant
        result["recycled_units"] = behavior.recycled_units
    return result


def _run_pool(
    cfg: TrainConfig,
    out: Path,
    workers: int,
    result: dict,
    conv_path: Path,
    t0: float,
    backend: TrialBackend | None = None,
) -> None:
    """The trials on `backend` (default: a local spawn pool, odin_mj.apps.backends); finished
    trials are written to `conv_path` as they end."""
    from tqdm import tqdm

    from odin_mj.apps.backends import LocalPoolBackend, TrialJob

    backend = backend if backend is not None else LocalPoolBackend()
    jobs = [TrialJob(cfg, k, str(out)) for k in range(cfg.trials)]
    bar = tqdm(
        total=cfg.trials * cfg.episodes, desc=f"train {cfg.behavior} {cfg.dof}", unit="episode"
    )
    # closing: an exception here (not in the backend's wait) still stops its workers at once.
    with contextlib.closing(backend.run(jobs, workers, bar.update)) as finished_trials:
        for trial, res in finished_trials:
            result["trials"][trial] = res
            finished = [t for t in result["trials"] if t is not None]
            atomic_write_json(
                conv_path, {**result, "trials": finished, "wall_time_s": time.perf_counter() - t0}
            )
    bar.close()


@contextlib.contextmanager
def _terminate_as_exit():
    """SIGTERM (``kill``, a batch scheduler) as SystemExit, so the pool's context managers stop
    the worker processes instead of leaving them running as orphans. Finished episodes are
    already checkpointed: rerunning the command resumes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


#: TrainConfig fields a run may grow when it is resumed: more trials (each its own seed, as if
#: the run had asked for them at first) and more episodes (each trial goes on from its last).
GROWABLE_FIELDS = ("trials", "episodes")


def resumable(old_train_config: dict, cfg: TrainConfig) -> bool:
    """Whether a run written with ``old_train_config`` (its convergence.json's) can be resumed
    as ``cfg``: the same settings, except that `GROWABLE_FIELDS` may grow. Fields added since
    the old run was written take their defaults."""
    old, new = {**TrainConfig().to_dict(), **old_train_config}, cfg.to_dict()
    if any(new[k] < old[k] for k in GROWABLE_FIELDS):
        return False
    return {k: v for k, v in old.items() if k not in GROWABLE_FIELDS} == {
        k: v for k, v in new.items() if k not in GROWABLE_FIELDS
    }


def train(
    cfg: TrainConfig,
    out: str | Path,
    workers: int = 1,
    backend: str | TrialBackend = "local",
    address: str | None = None,
) -> dict:
    """Run (or resume) all trials and write `out/convergence.json`; return its content.

    `backend`: where the trials run, "local" (a spawn pool) or "ray" (Ray tasks; `address`
    an existing cluster, default RAY_ADDRESS or a private local Ray), or a TrialBackend
    already made (a sweep's, shared by its cells; the caller closes it). The same seeds give
    the same convergence.json on every backend."""
    from odin_mj.apps.backends import make_backend

    # Made before any work: a missing Ray ends the run here, with nothing written.
    owned = make_backend(backend, address) if isinstance(backend, str) else None
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    conv_path = out / "convergence.json"
    if conv_path.exists():
        old = json.loads(conv_path.read_text())
        if not resumable(old.get("train_config", {}), cfg):
            raise ValueError(
                f"{out} holds a run with another configuration (only --trials and --episodes "
                "may grow on resume); choose a new --out"
            )
    result = {
        "behavior": cfg.behavior,
        "dof": cfg.dof,
        # The run's settings and, under "nql", the learner's full NQLConfig.
        "config": {
            **cfg.to_dict(),
            "nql": nql if isinstance(nql := _nql_config(cfg), dict) else nql.to_dict(),
            "mission": make_training_config(cfg).to_dict(),
        },
        "train_config": cfg.to_dict(),
        "trials": [None] * cfg.trials,
    }
    runner = owned if owned is not None else backend
    t0 = time.perf_counter()
    # An owned backend is closed (a private Ray stopped) however the run ends.
    with _terminate_as_exit(), owned if owned is not None else contextlib.nullcontext():
        _run_pool(cfg, out, workers, result, conv_path, t0, runner)
    result["wall_time_s"] = time.perf_counter() - t0
    atomic_write_json(conv_path, result)
    return result
