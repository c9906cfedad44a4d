"""`odin-mj sweep`: a grid of training runs, one table.

The grid is the product of the values given as JSON lists: ``--learner-set action_gap=[0.5,0.9]
--learner-set hidden=[[4,2],[32,32]]`` is four cells. A value that is not a list is fixed
across the grid (``--learner-set updates_per_step=1``); a list-valued field therefore takes a
list of lists, also for one value (``hidden=[[64,64]]``). Besides the learner's NQLConfig
fields, ``--tracker-set`` and ``--control-set`` sweep TrainConfig's ``tracker_overrides``
(the alpha-beta filter) and ``control_overrides`` (the velocity controller) the same way.

Every cell is an ordinary training run (``odin_mj.apps.train.train``) in ``<out>/<cell>/``, on
the sweep's backend, so a sweep resumes as a run does: a finished cell is read back, a cell
cut short resumes from its trials' checkpoints. Every cell is checked (and the backend made)
before the first one starts. After each cell ``<out>/sweep.json`` and ``<out>/sweep.md`` are
rewritten with what is finished; the JSON's ``complete`` says whether all cells are.

Per cell: the settings, the trials with an accumulated reward >= 900 in each episode (Fig. 11's
threshold, 90 % of its 1000 periods), the trials >= 900 in every episode from the 5th on, the
mean reward of episodes 5 to the last, the last episode's mean and the run's wall time (of the
invocation that finished it).
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import json
import math
import re
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from odin_mj.apps.backends import TrialBackend, make_backend
from odin_mj.apps.outputs import atomic_write_json, atomic_write_text, prepare_output_dir
from odin_mj.apps.provenance import footer, provenance
from odin_mj.apps.runlock import run_lock
from odin_mj.apps.train import train
from odin_mj.apps.trial import TrainConfig, resume_conflict
from odin_mj.learning.config import NQLConfig
from odin_mj.perception.tracker import TrackerConfig
from odin_mj.sim.control import ControllerConfig
from odin_mj.sim.files import MAX_CONVERGENCE_BYTES, FileRejected, read_json

#: Fig. 11's threshold of a learnt episode (accumulated reward over 1000 periods).
THRESHOLD = 900.0
#: Episodes from this one on (1-based) make the "from e5" columns.
FROM_EPISODE = 5
#: The grid's cap: each cell is a whole training run (Fig. 11's is 13 trials x 10 000 periods,
#: about 8 minutes on 2 cores), so 1000 cells are days of work.
MAX_CELLS = 1000
#: Option -> (TrainConfig field it fills, prefix of its settings in names and columns).
GROUPS = {
    "learner": ("learner_overrides", ""),
    "tracker": ("tracker_overrides", "tracker."),
    "control": ("control_overrides", "control."),
}
#: Option -> the configuration class whose fields it sets.
CONFIG_CLASSES = {"learner": NQLConfig, "tracker": TrackerConfig, "control": ControllerConfig}


@dataclass(frozen=True)
class Axis:
    """One swept setting: a field of a group and its values, in the order given."""

    group: str
    field: str
    values: tuple[Any, ...]

    @property
    def label(self) -> str:
        return GROUPS[self.group][1] + self.field


@dataclass(frozen=True)
class Cell:
    """One grid point: its folder name, the swept settings (label -> value) and its run."""

    name: str
    settings: dict[str, Any]
    cfg: TrainConfig


@dataclass(frozen=True)
class SweepPlan:
    base: TrainConfig
    axes: tuple[Axis, ...]
    fixed: dict[str, dict[str, Any]]
    cells: tuple[Cell, ...]


def _field_kinds(group: str) -> dict[str, str]:
    return {f.name: str(f.type).replace(" ", "") for f in dataclasses.fields(CONFIG_CLASSES[group])}


def _check_number_setting(group: str, name: str, value: Any, kind: str) -> None:
    """Tracker and controller settings are numbers (TrainConfig only checks their names; the
    learner's are checked in full by TrainConfig): a string here would fail deep in a run."""

    def number(v: Any, integer: bool) -> bool:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return False
        return isinstance(v, int) if integer else math.isfinite(v)

    if kind.startswith("tuple["):
        ok = isinstance(value, list) and bool(value) and all(number(v, False) for v in value)
        what = "a non-empty list of finite numbers"
    else:
        ok = number(value, kind == "int")
        what = "an integer" if kind == "int" else "a finite number"
    if not ok:
        raise ValueError(f"--{group}-set {name} must be {what}, got {json.dumps(value)}")


def _name_part(value: Any) -> str:
    """A value as it appears in a cell's folder name: JSON, lists joined by 'x' (hidden 32x32),
    anything outside [A-Za-z0-9._+-] as '-'."""
    if isinstance(value, list):
        text = "x".join(_name_part(v) for v in value)
    elif isinstance(value, str):
        text = value
    else:
        text = json.dumps(value)
    return re.sub(r"[^A-Za-z0-9._+-]", "-", text) or "-"


def plan_sweep(
    base: TrainConfig,
    learner: Sequence[tuple[str, Any]] = (),
    tracker: Sequence[tuple[str, Any]] = (),
    control: Sequence[tuple[str, Any]] = (),
) -> SweepPlan:
    """The grid's cells from (field, JSON value) pairs per group: a list is an axis, anything
    else fixed. Every cell's TrainConfig is made here, so an unknown field or a bad value ends
    the sweep before any work (ValueError naming it)."""
    axes: list[Axis] = []
    fixed: dict[str, dict[str, Any]] = {group: {} for group in GROUPS}
    for group, pairs in (("learner", learner), ("tracker", tracker), ("control", control)):
        kinds = _field_kinds(group)
        seen: set[str] = set()
        for name, value in pairs:
            option = f"--{group}-set {name}"
            if name in seen:
                raise ValueError(f"{option} is given twice; list its values once: {name}=[a,b]")
            seen.add(name)
            if name not in kinds:
                raise ValueError(
                    f"{option}: unknown field; {CONFIG_CLASSES[group].__name__} fields: "
                    f"{sorted(kinds)}"
                )
            is_list_field = kinds[name].startswith("tuple[")
            if not isinstance(value, list):
                if is_list_field:  # a JSON list here is an axis, so a list value needs [[...]]
                    raise ValueError(
                        f"{option} takes lists: write {name}=[[...]] for one value or "
                        f"{name}=[[...],[...]] for a grid axis, got {json.dumps(value)}"
                    )
                values = None
            else:
                values = value
                if not values:
                    raise ValueError(f"{option}: an empty list of values (a grid axis needs one)")
                if is_list_field and not all(isinstance(v, list) for v in values):
                    raise ValueError(
                        f"{option} takes lists: a grid axis of them is a list of lists, "
                        f"e.g. {name}=[[4,2],[32,32]]; for one value write "
                        f"{name}=[{json.dumps(value, separators=(',', ':'))}]"
                    )
                if len({json.dumps(v, sort_keys=True) for v in values}) < len(values):
                    raise ValueError(f"{option}: repeated values in {json.dumps(value)}")
            if group != "learner":
                for v in values if values is not None else [value]:
                    _check_number_setting(group, name, v, kinds[name])
            if values is None:
                fixed[group][name] = value
            else:
                axes.append(Axis(group, name, tuple(values)))
    count = math.prod(len(a.values) for a in axes)
    if count > MAX_CELLS:
        raise ValueError(
            f"the grid has {count} cells, above the cap of {MAX_CELLS} (each cell is a whole "
            "training run: split the sweep)"
        )
    cells = []
    names: set[str] = set()
    for point in itertools.product(*(a.values for a in axes)):
        overrides = {group: dict(fixed[group]) for group in GROUPS}
        for axis, value in zip(axes, point, strict=True):
            overrides[axis.group][axis.field] = value
        name = ",".join(f"{a.label}={_name_part(v)}" for a, v in zip(axes, point, strict=True))
        name = name or "base"
        if name in names:  # values that differ only in characters a folder name leaves out
            raise ValueError(f"two cells would share the folder name {name!r}")
        names.add(name)
        try:
            cfg = dataclasses.replace(
                base,
                **{
                    GROUPS[group][0]: {**getattr(base, GROUPS[group][0]), **overrides[group]}
                    for group in GROUPS
                },
            )
        except ValueError as exc:
            raise ValueError(f"cell {name}: {exc}") from None
        settings = {a.label: v for a, v in zip(axes, point, strict=True)}
        cells.append(Cell(name, settings, cfg))
    return SweepPlan(base, tuple(axes), fixed, tuple(cells))


def _read_conv(path: Path) -> dict | None:
    """A cell's convergence.json, None where there is none yet; ``FileRejected`` (a
    ValueError) for one that is not a regular file of at most ``MAX_CONVERGENCE_BYTES`` holding
    a JSON object, or whose trials are not objects with a list of episode rewards."""
    try:
        conv = read_json(path, MAX_CONVERGENCE_BYTES, "convergence file")
    except FileNotFoundError:
        return None
    trials = conv.get("trials", [])
    if not isinstance(trials, list) or not all(
        isinstance(t, dict) and isinstance(t.get("episode_rewards"), list) for t in trials
    ):
        raise FileRejected(f"{path}: not a convergence file ('trials' of episode rewards)")
    return conv


def _finished_run(cell: Cell, folder: Path) -> dict | None:
    """The cell's convergence.json if it holds all its trials and episodes, else None."""
    conv = _read_conv(folder / "convergence.json")
    if conv is None or resume_conflict(folder, cell.cfg) is not None:
        return None
    trials = conv.get("trials", [])
    if len(trials) < cell.cfg.trials or "wall_time_s" not in conv:
        return None
    if any(len(t["episode_rewards"]) < cell.cfg.episodes for t in trials):
        return None
    return conv


def summarise(rewards: np.ndarray) -> dict[str, Any]:
    """The table's numbers from episode rewards (trials x episodes)."""
    late = rewards[:, FROM_EPISODE - 1 :]
    return {
        "trials_ge_900_per_episode": (rewards >= THRESHOLD).sum(axis=0).astype(int).tolist(),
        "trials_ge_900_from_e5": int((late >= THRESHOLD).all(axis=1).sum()) if late.size else None,
        "mean_from_e5": float(late.mean()) if late.size else None,
        "mean_last_episode": float(rewards[:, -1].mean()),
    }


def _payload(plan: SweepPlan, runs: dict[str, dict], wall_time_s: float) -> dict[str, Any]:
    cells = []
    for cell in plan.cells:
        entry: dict[str, Any] = {"name": cell.name, "settings": cell.settings, "run": cell.name}
        conv = runs.get(cell.name)
        if conv is None:
            entry["finished"] = False
        else:
            rewards = np.array([t["episode_rewards"] for t in conv["trials"]], dtype=float)
            entry.update(finished=True, **summarise(rewards), wall_time_s=conv["wall_time_s"])
            entry["episode_rewards"] = rewards.tolist()
        cells.append(entry)
    return {
        "base": plan.base.to_dict(),
        "axes": {a.label: list(a.values) for a in plan.axes},
        "fixed": {
            GROUPS[g][1] + k: v for g, fields in plan.fixed.items() for k, v in fields.items()
        },
        "threshold": THRESHOLD,
        "from_episode": FROM_EPISODE,
        "complete": all(c["finished"] for c in cells),
        "wall_time_s": wall_time_s,
        "cells": cells,
        "provenance": provenance(seed=plan.base.seed),
    }


def _short(value: Any) -> str:
    return json.dumps(value, separators=(",", ":"))


def table(payload: dict[str, Any]) -> str:
    """sweep.md from sweep.json's content."""
    base = payload["base"]
    episodes = base["episodes"]
    labels = list(payload["axes"])
    head = " ".join(f"e{i + 1}" for i in range(episodes))
    last = f"e{episodes}"
    late = f"e{FROM_EPISODE}..{last}" if episodes >= FROM_EPISODE else f"e{FROM_EPISODE}.."
    short = f' ("-": fewer than {FROM_EPISODE} episodes)' if episodes < FROM_EPISODE else ""
    on = {True: "on", False: "off"}
    switches = (
        f"learner `{base['learner']}`, seed {base['seed']}, velocity input "
        f"{base['velocity_input']}, own-velocity input {on[base['own_velocity_input']]}, "
        f"saturated reset {on[base['saturated_reset']]}, ground truth "
        f"{on[base['ground_truth']]}, re-placement every {base['replace_every']}"
    )
    fixed = ", ".join(f"`{k}={_short(v)}`" for k, v in payload["fixed"].items()) or "none"
    grid = " x ".join(f"`{k}` in {_short(v)}" for k, v in payload["axes"].items()) or "none"
    done = sum(c["finished"] for c in payload["cells"])
    lines = [
        f"# Sweep: {base['behavior']} {base['dof']}, {base['trials']} trials x {episodes} "
        f"episodes x {base['iterations']} iterations",
        "",
        f"Base: {switches}. Fixed: {fixed}. Grid: {grid}; {len(payload['cells'])} cells, "
        f"{done} finished. Columns: trials with an accumulated reward >= {THRESHOLD:g} in each "
        f'episode; ">= {THRESHOLD:g} from e{FROM_EPISODE}": trials >= {THRESHOLD:g} in every '
        f"episode from the {FROM_EPISODE}th on; the mean reward of episodes {late} and of "
        f"{last}{short}; the run's wall time. Each cell's run: `<cell>/convergence.json`.",
        "",
        "| cell | "
        + "".join(f"{k} | " for k in labels)
        + f"trials >= {THRESHOLD:g}, {head} | >= {THRESHOLD:g} from e{FROM_EPISODE} | "
        f"mean {late} | mean {last} | wall time (s) |",
        "|---|" + "---|" * len(labels) + "---|---|---|---|---|",
    ]
    for c in payload["cells"]:
        values = "".join(f"{_short(c['settings'][k])} | " for k in labels)
        if not c["finished"]:
            lines.append(f"| {c['name']} | {values}not run | | | | |")
            continue
        counts = " ".join(str(n) for n in c["trials_ge_900_per_episode"])
        n = len(c["episode_rewards"])
        from_e5 = "-" if c["trials_ge_900_from_e5"] is None else f"{c['trials_ge_900_from_e5']}/{n}"
        mean_late = "-" if c["mean_from_e5"] is None else f"{c['mean_from_e5']:.0f}"
        lines.append(
            f"| {c['name']} | {values}{counts} | {from_e5} | {mean_late} | "
            f"{c['mean_last_episode']:.0f} | {c['wall_time_s']:.0f} |"
        )
    return "\n".join([*lines, "", footer(payload["provenance"])]) + "\n"


def run_sweep(
    plan: SweepPlan,
    out: str | Path,
    workers: int = 1,
    backend: str | TrialBackend = "local",
    address: str | None = None,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run (or resume) every cell of `plan` under `out`; write and return sweep.json's
    content. `backend` and `address` as for ``train``: one backend (one Ray start) serves
    all the cells."""
    owned = make_backend(backend, address) if isinstance(backend, str) else None
    runner = owned if owned is not None else backend
    out = prepare_output_dir(out)
    log = log or (lambda line: print(line, file=sys.stderr, flush=True))
    # One live sweep per folder (odin_mj.apps.runlock); each cell's train locks its own.
    with run_lock(out), owned if owned is not None else contextlib.nullcontext():
        # A folder holding another configuration's run would stop the sweep half-way: check now.
        for cell in plan.cells:
            conflict = resume_conflict(out / cell.name, cell.cfg)
            if conflict:
                raise ValueError(
                    f"{out / cell.name} holds a run with another configuration ({conflict}); "
                    "choose a new --out"
                )
        runs: dict[str, dict] = {}
        t0 = time.perf_counter()

        def write() -> dict[str, Any]:
            payload = _payload(plan, runs, time.perf_counter() - t0)
            atomic_write_json(out / "sweep.json", payload)
            atomic_write_text(out / "sweep.md", table(payload))
            return payload

        for k, cell in enumerate(plan.cells, 1):
            folder = out / cell.name
            conv = _finished_run(cell, folder)
            if conv is not None:
                log(f"sweep cell {k}/{len(plan.cells)} {cell.name}: finished, read back")
            else:
                log(f"sweep cell {k}/{len(plan.cells)} {cell.name}")
                conv = train(cell.cfg, folder, workers, runner)
            runs[cell.name] = conv
            write()
        return write()
