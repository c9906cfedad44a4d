"""Why the vehicle runs into obstacles: what the sonar ring saw before each contact.

Reruns, from a finished obstacle benchmark (``odin-mj benchmark --obstacles ...``), the missions
of one coordinator that touched something, with a hook that records every behavior period:
each obstacle's hull clearance and the body-frame direction of its nearest point
(``mujoco.mj_geomDistance``), and for each sonar beam which geom its first echo came from (its
3 x 3 rays cast again with ``mujoco.mj_ray`` along the beam camera's pixel centres, the
rangefinder's rays). Each contact onset (an obstacle's clearance at or below ``--touch`` after
a period above it) is then classed by what the horizontal beams returned from that obstacle in
the last period before it (``classify``; the beams of the ``--window`` periods before are listed
beside):

- ``blind``: no horizontal beam echoed from it: it lay between the beams (the ring has eight
  12-degree beams: front, back, left, right, up, down and the two front diagonals);
- ``diagonal``: only the 45-degree beams echoed from it: Table I's codification takes their
  nearest return into the activation but into no axis of the centre
  (``odin_mj.perception.sonar.AXIS_COMPONENT_MIN``), so the behavior was told "close" but not
  where;
- ``axis``: the front, back, left or right beam echoed from it: the centre held it, and the
  command still went in.

    python training/collision_causes.py runs/obstacles --coordinator hybrid \
        --out renders/obstacles/collision-causes.json

The missions are the benchmark's (same paths, scenes, seeds, weights and length), rerun here in
lockstep; a rerun whose contact count differs from the benchmark's is reported as such.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np

from odin_mj.apps.mission_geometry import cruise_start_time
from odin_mj.apps.provenance import provenance
from odin_mj.behavior.agent import WEIGHTS_DIR, load_agent
from odin_mj.perception.pipeline import PerceptionConfig
from odin_mj.sim import names
from odin_mj.tasks.environment import make_task_environment
from odin_mj.tasks.lockstep import run_periods_lockstep
from odin_mj.tasks.mission import MissionConfig, load_path
from odin_mj.tasks.registry import task_spec

HORIZONTAL_AXIS_BEAMS = (0, 1, 2, 3)  # sonar_1..4: front, back, left, right
DIAGONAL_BEAMS = (6, 7)  # sonar_7, sonar_8: front-left, front-right


def _beam_rays(model: mujoco.MjModel) -> tuple[list[int], np.ndarray]:
    """The beam cameras and their rays' directions in each camera's frame (9 x 3): the centres
    of a 3 x 3 image over the camera's vertical field of view."""
    cams = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, b) for b in names.SONAR_BEAMS]
    half = math.tan(math.radians(float(model.cam_fovy[cams[0]])) / 2.0)
    offsets = (-2.0 / 3.0 * half, 0.0, 2.0 / 3.0 * half)
    rays = np.array([[u, v, -1.0] for v in offsets for u in offsets])
    return cams, rays / np.linalg.norm(rays, axis=1, keepdims=True)


class _Recorder:
    """The per-period record of one mission (module docstring)."""

    def __init__(self, physics) -> None:  # noqa: ANN001
        self.physics = physics
        m = physics.model.ptr
        surround = physics.surroundings  # the geoms the hull can touch (odin_mj.sim.clearance)
        self.hull, self.obstacles = surround.hull, [int(g) for g in surround.others]
        self.vehicle = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, names.VEHICLE_BODY)
        self.cams, self.rays = _beam_rays(m)
        self.rows: list[dict] = []
        self._fromto = np.zeros(6)
        self._geomid = np.zeros(1, dtype=np.int32)

    def __call__(self, period) -> None:  # noqa: ANN001
        m, d = self.physics.model.ptr, self.physics.data.ptr
        rot = self.physics.rotation_world()
        centre = self.physics.position_world()
        clear, bearing = {}, {}
        for g in self.obstacles:
            dist = mujoco.mj_geomDistance(m, d, self.hull, g, 100.0, self._fromto)
            clear[g] = float(dist)
            direction = rot.T @ (self._fromto[3:] - centre)
            bearing[g] = math.degrees(math.atan2(direction[1], direction[0]))
        echo = []
        for cam in self.cams:
            best, best_geom = np.inf, -1
            for ray in self.rays:
                vec = d.cam_xmat[cam].reshape(3, 3) @ ray
                r = mujoco.mj_ray(m, d, d.cam_xpos[cam], vec, None, 1, self.vehicle, self._geomid)
                if 0.0 <= r < best:
                    best, best_geom = r, int(self._geomid[0])
            echo.append(best_geom if best <= 5.0 else -1)
        self.rows.append(
            dict(
                t=float(d.time),
                clearance=clear,
                bearing=bearing,
                echo=echo,
                activation=float(period.new.obstacle.activation),
                centre=period.new.obstacle.centre.tolist(),
                command=np.asarray(period.command).tolist(),
            )
        )


def classify(rows: list[dict], touch: float, window: int) -> list[dict]:
    """Every contact onset in one mission's record, classed by what the horizontal beams
    echoed from the touched obstacle in the last period before it (the percept the command
    applied during the period of the contact was decided on; the up and down beams, which
    graze a pillar only from a hull's width away, count for nothing here)."""
    events = []
    for g in rows[0]["clearance"] if rows else []:
        for k in range(1, len(rows)):
            if not (rows[k]["clearance"][g] <= touch < rows[k - 1]["clearance"][g]):
                continue
            last = {b for b, e in enumerate(rows[k - 1]["echo"]) if e == g}
            if last & set(HORIZONTAL_AXIS_BEAMS):
                kind = "axis"
            elif last & set(DIAGONAL_BEAMS):
                kind = "diagonal"
            else:
                kind = "blind"
            seen = sorted(
                {b for r in rows[max(0, k - window) : k] for b, e in enumerate(r["echo"]) if e == g}
            )
            events.append(
                dict(
                    geom=g,
                    t=rows[k]["t"],
                    kind=kind,
                    beams_last=sorted(last),
                    beams_window=seen,
                    bearing_deg=rows[k - 1]["bearing"][g],
                    clearance_before_m=rows[k - 1]["clearance"][g],
                    activation_before=rows[k - 1]["activation"],
                    centre_before=rows[k - 1]["centre"],
                    command_during=rows[k]["command"],
                )
            )
    return sorted(events, key=lambda e: e["t"])


def _mission_config(saved: dict | None) -> MissionConfig:
    """The benchmark's mission config (``settings["mission_config"]``, None: the default): the
    default with the saved perception's plain switches (water, gate, sonar rule...); anything
    else that differs from the default ends the run (not supported here)."""
    cfg = MissionConfig()
    if saved is None:
        return cfg
    fields = {f.name for f in dataclasses.fields(PerceptionConfig)}
    plain = {
        k: v
        for k, v in saved.get("perception", {}).items()
        if k in fields and isinstance(v, (str, bool, int, float))
    }
    cfg = replace(cfg, perception=replace(cfg.perception, **plain))
    if json.loads(json.dumps(cfg.to_dict())) != json.loads(json.dumps(saved)):
        sys.exit(
            "the benchmark's mission config differs from the default beyond perception "
            "switches: not supported here"
        )
    return cfg


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("benchmark", type=Path, help="a finished obstacle benchmark's folder")
    p.add_argument("--coordinator", default="hybrid")
    p.add_argument("--touch", type=float, default=0.02, help="contact clearance, m")
    p.add_argument("--window", type=int, default=5, help="periods looked back")
    p.add_argument("--out", type=Path, required=True, help="the JSON written")
    a = p.parse_args(argv)
    saved = json.loads((a.benchmark / "benchmark.json").read_text())
    settings = saved["settings"]
    scenes = {s["path"]: s for s in settings.get("scenes", [])}
    if not scenes:
        sys.exit(f"{a.benchmark}: not an obstacle benchmark (no scenes in benchmark.json)")
    runs = [r for r in saved["runs"] if r["coordinator"] == a.coordinator and r["collisions"]]
    if not runs:
        sys.exit(f"{a.benchmark}: no run of {a.coordinator!r} touched anything")
    weights = settings.get("weights")
    envs, agents, recorders = [], [], []
    n = int(round(settings["seconds"] / MissionConfig().period_s))
    for run in runs:
        agent = load_agent(weights or WEIGHTS_DIR, a.coordinator)
        cfg = _mission_config(settings.get("mission_config"))
        cfg = replace(
            cfg,
            target_path=settings["path_files"][run["path"]],
            perception=replace(cfg.perception, velocity_input=agent.velocity_input),
        )
        path = load_path(cfg.target_path)
        rng = np.random.default_rng(run["seed"])
        t0 = 0.0 if run["seed"] == 0 else cruise_start_time(path, rng)
        spec = replace(task_spec("odin", "follow"), model=scenes[run["path"]]["file"])
        env = make_task_environment(
            spec, cfg, seed=run["seed"], time_limit=np.inf, path=path, path_time0=t0
        )
        envs.append(env)
        agents.append(agent)
        recorders.append(_Recorder(env.physics))
    run_periods_lockstep(envs, agents, n, learn=False, on_period=recorders)
    out_runs, counts = [], {"blind": 0, "diagonal": 0, "axis": 0}
    for run, env, rec in zip(runs, envs, recorders, strict=True):
        events = classify(rec.rows, a.touch, a.window)
        for e in events:
            counts[e["kind"]] += 1
        out_runs.append(
            dict(
                path=run["path"],
                seed=run["seed"],
                benchmark_collisions=run["collisions"],
                rerun_collisions=int(env.physics.vehicle.contact_events),
                events=events,
            )
        )
        env.task.close()
    result = dict(
        provenance=provenance(),
        benchmark=str(a.benchmark),
        coordinator=a.coordinator,
        touch_m=a.touch,
        window_periods=a.window,
        onsets=counts,
        runs=out_runs,
    )
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(result, indent=1))
    same = sum(r["benchmark_collisions"] == r["rerun_collisions"] for r in out_runs)
    print(
        f"{a.coordinator}: {len(runs)} runs with contacts ({same} rerun with the same count); "
        f"contact onsets: {counts}; wrote {a.out}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
