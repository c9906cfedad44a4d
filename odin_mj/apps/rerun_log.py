"""`odin-mj mission --rerun FILE.rrd`: the mission as a Rerun recording, to scrub through.

The MP4 shows the chase view and log.json the numbers; neither puts what the vehicle sensed
beside what it decided. This recording logs, on one timeline (``sim_time``, the simulated
time), every behavior period:

- ``world/vehicle``, ``world/target``: the positions in the pool's frame (z up, metres), and,
  once the mission ends, ``world/paths/vehicle`` and ``world/paths/target``: the whole paths as
  line strips (logged static, so they show at every time); ``world/pool``: the pool's walls;
- ``world/sonar``: the eight beams with a return, as 3-D rays from the transducers to the echo;
  ``sonar/range``: the eight ranges (m; NaN for no return);
- ``camera/image``: the onboard camera frame (JPEG), with ``camera/image/detection``: the
  detector's blob (its centroid and a box of its apparent radius; cleared when none);
- ``coordinator/activation/<behavior>``: each behavior's activation a in [0, 1], and
  ``coordinator/command``: the coordinated velocity (normalised, body frame);
- ``behaviors/<behavior>/command``: each behavior's proposed velocity (normalised, body frame);
- ``tracking/error``: the true target error (m, body frame), as in Fig. 12.

rerun-sdk is an optional extra (``pip install 'odin-mj[viz]'``), imported only when a recording
is made. The file is written under a temporary name beside FILE and moved onto it when the
mission ends, so FILE only ever holds a finished recording. Open it with ``rerun FILE.rrd``.
"""

from __future__ import annotations

import os
import weakref
from pathlib import Path
from typing import Any

import numpy as np

from odin_mj.perception.camera import DESIRED_TARGET_POSITION_BODY
from odin_mj.sim import names
from odin_mj.sim.params import HULL_RADIUS
from odin_mj.sim.pool import POOL_INTERIOR_BOUNDS

__all__ = ["TIMELINE", "RerunLog", "import_rerun"]

#: The recording's timeline: the simulated time, seconds.
TIMELINE = "sim_time"
#: JPEG quality of the camera frames (a 600 s mission's frames are 35 MB raw; its whole
#: recording, 4.2 MB).
JPEG_QUALITY = 90
AXES = ("x", "y", "z")
#: The vehicle and the target in the colours of Figs. 13-15 (matplotlib's C0 and C3).
COLOURS = {"vehicle": (31, 119, 180), "target": (214, 39, 40)}


def import_rerun() -> Any:
    """The rerun module, or OSError naming the extra to install (one line for the CLI)."""
    try:
        import rerun
    except ImportError:
        raise OSError("--rerun needs the rerun-sdk package: pip install 'odin-mj[viz]'") from None
    return rerun


def _remove_partial(recording: Any, tmp: Path) -> None:
    recording.disconnect()
    tmp.unlink(missing_ok=True)


class RerunLog:
    """A mission's Rerun recording (module docstring): `record` each period, then `close`."""

    def __init__(self, path: str | os.PathLike, physics: Any) -> None:
        """`physics`: the mission's (its sonar geometry and target size are read once)."""
        self._rr = rr = import_rerun()
        self.path = Path(path)
        if self.path.suffix != ".rrd":
            raise ValueError(f"a Rerun recording is a .rrd file, got {self.path}")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(f".{self.path.stem}.partial-{os.getpid()}.rrd")
        self._rec = rr.RecordingStream("odin_mj_mission")
        self._rec.save(self._tmp)
        # A log dropped unclosed (its mission raised) leaves no partial file behind.
        self._finalizer = weakref.finalize(self, _remove_partial, self._rec, self._tmp)
        self._origins, self._directions = physics.sonar_geometry_body()
        self._vehicle: list[np.ndarray] = []
        self._target: list[np.ndarray] = []
        target_radius = float(physics.named.model.geom_size[names.TARGET_GEOM][0])
        self._radii = {"vehicle": HULL_RADIUS, "target": target_radius}
        self._behaviors: set[str] = set()
        self._static()

    def _static(self) -> None:
        rr, rec = self._rr, self._rec
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        low = np.array([lo for lo, _ in POOL_INTERIOR_BOUNDS])
        high = np.array([hi for _, hi in POOL_INTERIOR_BOUNDS])
        box = rr.Boxes3D(centers=[(low + high) / 2], half_sizes=[(high - low) / 2], labels="pool")
        rec.log("world/pool", box, static=True)
        series = {
            "sonar/range": [f"beam {k}" for k in range(len(self._origins))],
            "coordinator/command": list(AXES),
            "tracking/error": list(AXES),
        }
        for entity, labels in series.items():
            rec.log(entity, rr.SeriesLines(names=labels), static=True)

    def record(self, period: Any, physics: Any) -> None:
        """Log one behavior period (an ``odin_mj.tasks.episode.Period``) at the physics' time."""
        rr, rec = self._rr, self._rec
        rec.set_time(TIMELINE, duration=float(physics.data.time))
        percept, decision = period.new, period.decision
        position = physics.position_world()
        rotation = physics.rotation_world()
        target = physics.target_position_world()
        self._vehicle.append(position)
        self._target.append(target)
        for name, where in (("vehicle", position), ("target", target)):
            rec.log(
                f"world/{name}",
                rr.Points3D([where], radii=self._radii[name], colors=[COLOURS[name]], labels=name),
            )
        ranges = np.asarray(percept.sonar_ranges, dtype=float)
        hit = np.isfinite(ranges)
        origins = position + self._origins[hit] @ rotation.T
        rays = (self._directions[hit] * ranges[hit, None]) @ rotation.T
        rec.log("world/sonar", rr.Arrows3D(origins=origins, vectors=rays, colors=(250, 200, 0)))
        rec.log("sonar/range", rr.Scalars(np.where(hit, ranges, np.nan)))
        if percept.frame is not None:
            rec.log("camera/image", rr.Image(percept.frame).compress(jpeg_quality=JPEG_QUALITY))
        det = percept.detection
        if det is not None and np.isfinite(det.radius_px):
            r = float(det.radius_px)
            rec.log(
                "camera/image/detection",
                rr.Boxes2D(centers=[det.centroid_px], half_sizes=[(r, r)], labels="detector"),
            )
        else:
            rec.log("camera/image/detection", rr.Clear(recursive=False))
        for name, response in decision.responses.items():
            if name not in self._behaviors:  # its series' names, once
                self._behaviors.add(name)
                rec.log(f"behaviors/{name}/command", rr.SeriesLines(names=AXES), static=True)
            rec.log(f"coordinator/activation/{name}", rr.Scalars(float(response.activation)))
            rec.log(f"behaviors/{name}/command", rr.Scalars(response.velocity))
        rec.log("coordinator/command", rr.Scalars(np.asarray(period.command, dtype=float)))
        error = physics.target_position_body() - DESIRED_TARGET_POSITION_BODY
        rec.log("tracking/error", rr.Scalars(error))

    def close(self) -> Path:
        """Log the whole paths, finish the file and move it onto `path`; return the path."""
        rr, rec = self._rr, self._rec
        for name, points in (("vehicle", self._vehicle), ("target", self._target)):
            if points:
                strip = rr.LineStrips3D([np.array(points)], colors=[COLOURS[name]], labels=name)
                rec.log(f"world/paths/{name}", strip, static=True)
        self._finalizer.detach()
        try:
            rec.flush()
            rec.disconnect()
            os.replace(self._tmp, self.path)
        except BaseException:
            self._tmp.unlink(missing_ok=True)
            raise
        return self.path
