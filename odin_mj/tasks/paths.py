"""The moving target's closed 3D path (paper section V), loaded from CSV waypoints.

A path file has the header ``t,x,y,z`` and one waypoint per line: time in seconds, position in
metres in the world frame (MuJoCo z-up; pool interior x in [-8, 8], y in [-10, 10], z in [-8, 0]
with the water surface at z = 0). The path is closed and repeats: the last waypoint must repeat
the first position, and its time minus the first time is the period. The loader does not close
an open path itself, since it could only guess how long the closing leg should take.

Interpolation is a periodic cubic Hermite curve in t (Catmull-Rom: the velocity at a waypoint is
the mean velocity between its neighbours), C1, so the target's velocity is continuous around
the loop. Two consecutive waypoints at the same position are a dwell: the tangents at both ends
are zero, so the target stops exactly there. A Catmull-Rom curve can overshoot its waypoints a
little, so the bounds and the speed limit are checked on the densely sampled curve, not only at
the waypoints. (Shape-preserving PCHIP tangents would not overshoot, but they stop each
coordinate at each of its local extremes, which makes the target lurch from waypoint to
waypoint.)

Shipped paths live in ``odin_mj/data/paths`` (``load_shipped_path("default")``). The mission's
two paths follow one rule, stated here because the tracking target depends on it: each loop
takes the target once to a side wall and once to the floor, to 1.6 m from each (Table I's
danger distance), with a 5 s dwell there, and keeps the follower's desired position in free
water (hull clearance > 3.2 m from every wall and the floor) for about two thirds of the loop.
At the wall and the floor the follower's desired position has 1.3 m of hull clearance, inside
Table I's danger band, so obstacle avoidance must hold ODIN short of it, as in the paper's
Figs. 14-15; the learnt obstacle avoidance, merged by the paper's coordination rule, holds
ODIN 2.0-2.4 m off a face (measured), so the tracking error there is about 1 m by design
(section V: "the tracking error increased"), and how long a path lingers there sets the
mission's RMSE. The ``walls`` paths go closer and linger about twice as long.

* ``default.csv`` (period 275 s) starts at (0, 2, -4) with an 8 s dwell, loops through free
  water, then takes the target to x = 6.4 (1.6 m from the right wall x = +8) at z = -3.5 and
  later to z = -6.4 (1.6 m above the floor) at x = 0.5; y in [2, 4.6], z in [-6.4, -2.5];
  speed 0-0.18 m/s. The desired position is within 3.2 m of a face for 33 % of the loop.
* ``holdout.csv`` (period 236 s), the same rule and start, another shape: floor first
  (z = -6.4 at x = -1), then the left wall (x = -6.4) at z = -3; x in [-6.4, 2.6]; speed
  0-0.19 m/s; 37 % of the loop within 3.2 m of a face. It is for checking that nothing was
  tuned on the default path.
* ``walls.csv`` (period 241.5 s) and ``walls-holdout.csv`` (218.75 s): the first shipped
  paths, which go to 0.55 m from the right (left) wall and the floor with 9.2 s (10 s) dwells
  and keep the desired position within 3.2 m of a face for 57 % of the loop: a stress case for
  the trade between tracking and clearance.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from odin_mj.sim.files import read_regular
from odin_mj.sim.pool import POOL_INTERIOR_BOUNDS

#: Radius of the spherical target, metres: the default margin kept from every pool face.
TARGET_RADIUS_M = 0.25
#: Fastest the target may move, m/s (ODIN's top speed is about 0.33 m/s, section V).
TARGET_MAX_SPEED_MPS = 0.3
#: Where the shipped path CSVs are.
PATHS_DIR = Path(__file__).resolve().parents[1] / "data" / "paths"

HEADER = ("t", "x", "y", "z")
#: Samples per segment when checking the interpolated curve's speed and bounds.
_SAMPLES_PER_SEGMENT = 200
#: Tolerance, metres, on the closure test (last waypoint == first).
_CLOSURE_TOL_M = 1e-9
#: Most waypoints a path may have: the curve is checked at 200 samples a segment, so this bounds
#: the check's memory (~0.2 GB) and time. The shipped paths have 11-15.
MAX_WAYPOINTS = 10_000
#: Largest path file read (bytes): 10 000 waypoints take well under 1 MB; the shipped files are
#: 180-217 bytes.
MAX_FILE_BYTES = 10_000_000


def _tangents(times: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Periodic Catmull-Rom tangents (n, 3) at each knot, m/s; knot n-1 repeats knot 0.

    The tangent at a knot is the mean velocity between its two neighbours,
    ``(P[i+1] - P[i-1]) / (t[i+1] - t[i-1])``, except at either end of a dwell (a leg of zero
    length), where it is zero so that the target really stops there instead of drifting.
    """
    h = np.diff(times)  # (n-1,)
    chord = np.diff(points, axis=0)  # (n-1, 3)
    # Knot i sits between leg i-1 (wrapping to the last leg) and leg i.
    m = (np.roll(chord, 1, axis=0) + chord) / (np.roll(h, 1) + h)[:, None]
    still = np.linalg.norm(chord, axis=1) < _CLOSURE_TOL_M
    m[still | np.roll(still, 1)] = 0.0
    return np.vstack([m, m[:1]])


def _hermite(
    s: np.ndarray, h: np.ndarray, p0: np.ndarray, p1: np.ndarray, m0: np.ndarray, m1: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Cubic Hermite position and d/dt on segments of duration h at fractions s in [0, 1]."""
    s = s[:, None]
    h = h[:, None]
    s2, s3 = s * s, s * s * s
    pos = (
        (2 * s3 - 3 * s2 + 1) * p0
        + (s3 - 2 * s2 + s) * h * m0
        + (-2 * s3 + 3 * s2) * p1
        + (s3 - s2) * h * m1
    )
    vel = (
        (6 * s2 - 6 * s) * p0
        + (3 * s2 - 4 * s + 1) * h * m0
        + (-6 * s2 + 6 * s) * p1
        + (3 * s2 - 2 * s) * h * m1
    ) / h
    return pos, vel


class TargetPath:
    """A closed, looping target trajectory in the world frame.

    Build it with ``from_csv``, ``from_waypoints`` or ``load_shipped_path``; each validates the
    waypoints (see ``from_waypoints``). Times are seconds, positions metres, velocities m/s.
    """

    def __init__(self, waypoints: np.ndarray) -> None:
        """Wrap already-validated (n, 4) waypoints [t, x, y, z]; use the classmethods instead."""
        self._wp = np.array(waypoints, dtype=float, copy=True)
        self._wp.setflags(write=False)
        self._t = self._wp[:, 0]
        self._p = self._wp[:, 1:]
        self._m = _tangents(self._t, self._p)

    # -- construction ------------------------------------------------------------------------

    @classmethod
    def from_csv(
        cls,
        path: str | Path,
        bounds: Sequence[tuple[float, float]] = POOL_INTERIOR_BOUNDS,
        margin_m: float = TARGET_RADIUS_M,
        max_speed: float = TARGET_MAX_SPEED_MPS,
    ) -> TargetPath:
        """Load and validate a ``t,x,y,z`` CSV file.

        Error messages name the offending *file line* (1-based, the header is line 1, blank
        lines are skipped but counted) and the problem.

        Raises:
            FileNotFoundError: the file does not exist (message holds the path).
            ValueError: not a regular file (a folder, FIFO, device), not a UTF-8 text file,
                too large, bad header, wrong column count,
                non-numeric or non-finite value, or any check of ``from_waypoints`` failing.
        """
        path = Path(path)
        try:  # a regular file only (not a folder, FIFO or device), at most MAX_FILE_BYTES
            raw = read_regular(path, MAX_FILE_BYTES, "t,x,y,z CSV file")
        except FileNotFoundError:
            raise FileNotFoundError(
                f"target path file not found: {path} (shipped paths: {', '.join(SHIPPED_PATHS)})"
            ) from None
        try:
            rows, labels = cls._read_rows(path, raw.decode("utf-8-sig"))
        except UnicodeDecodeError:
            raise ValueError(f"{path}: not a UTF-8 text file (a t,x,y,z CSV is expected)") from None
        except csv.Error as exc:
            raise ValueError(f"{path}: not a readable CSV file ({exc})") from None
        array = np.array(rows, dtype=float).reshape(-1, 4)
        return cls._validated(array, labels, bounds, margin_m, max_speed, source=str(path))

    @staticmethod
    def _read_rows(path: Path, text: str) -> tuple[list[list[float]], list[str]]:
        rows: list[list[float]] = []
        labels: list[str] = []
        with io.StringIO(text, newline="") as fh:
            reader = csv.reader(fh)
            header = next(reader, None)
            if header is None or tuple(c.strip() for c in header) != HEADER:
                raise ValueError(f"{path} line 1: header must be exactly 't,x,y,z', got {header!r}")
            for line_no, cells in enumerate(reader, start=2):
                if not cells or all(not c.strip() for c in cells):
                    continue
                where = f"{path} line {line_no}"
                if len(cells) != len(HEADER):
                    raise ValueError(
                        f"{where}: expected 4 columns (t,x,y,z), got {len(cells)}: {cells!r}"
                    )
                values = []
                for name, cell in zip(HEADER, cells, strict=True):
                    try:
                        value = float(cell)
                    except ValueError:
                        raise ValueError(
                            f"{where}: column '{name}' is not a number: {cell.strip()!r}"
                        ) from None
                    if not math.isfinite(value):
                        raise ValueError(f"{where}: column '{name}' is not finite: {value}")
                    values.append(value)
                rows.append(values)
                labels.append(where)
        return rows, labels

    @classmethod
    def from_waypoints(
        cls,
        waypoints: np.ndarray,
        bounds: Sequence[tuple[float, float]] = POOL_INTERIOR_BOUNDS,
        margin_m: float = TARGET_RADIUS_M,
        max_speed: float = TARGET_MAX_SPEED_MPS,
    ) -> TargetPath:
        """Validate (n, 4) waypoints [t s, x m, y m, z m] (world frame) and build the path.

        Checks, in order: finite numbers; at least 2 waypoints; t strictly increasing; every
        waypoint inside ``bounds`` shrunk by ``margin_m`` on each face; the path closed (last
        position equals the first); the interpolated curve, sampled densely, inside the same
        box and never faster than ``max_speed``. Messages name the 1-based data *row*.

        Raises:
            ValueError: a check fails; the message names the row and the problem.
        """
        array = np.asarray(waypoints, dtype=float)
        if array.ndim != 2 or array.shape[1] != 4:
            raise ValueError(f"waypoints must have shape (n, 4) [t, x, y, z], got {array.shape}")
        labels = [f"row {i + 1}" for i in range(len(array))]
        for i, row in enumerate(array):
            bad = [name for name, v in zip(HEADER, row, strict=True) if not math.isfinite(v)]
            if bad:
                raise ValueError(f"{labels[i]}: column '{bad[0]}' is not finite: {row}")
        return cls._validated(array, labels, bounds, margin_m, max_speed, source="waypoints")

    @classmethod
    def _validated(
        cls,
        wp: np.ndarray,
        labels: list[str],
        bounds: Sequence[tuple[float, float]],
        margin_m: float,
        max_speed: float,
        source: str,
    ) -> TargetPath:
        if len(wp) < 2:
            raise ValueError(f"{source}: a path needs at least 2 waypoints, got {len(wp)}")
        if len(wp) > MAX_WAYPOINTS:
            raise ValueError(f"{source}: at most {MAX_WAYPOINTS} waypoints, got {len(wp)}")
        for i in range(1, len(wp)):
            if not wp[i, 0] > wp[i - 1, 0]:
                raise ValueError(
                    f"{labels[i]}: t must be strictly increasing, got t={wp[i, 0]:g} after "
                    f"t={wp[i - 1, 0]:g}"
                )
        lo = np.array([b[0] for b in bounds], dtype=float) + margin_m
        hi = np.array([b[1] for b in bounds], dtype=float) - margin_m
        if np.any(lo > hi):
            raise ValueError(f"margin {margin_m} m leaves no room inside bounds {bounds}")

        def box() -> str:
            return ", ".join(
                f"{n} in [{a:g}, {b:g}]" for n, a, b in zip("xyz", lo, hi, strict=True)
            )

        for i, p in enumerate(wp[:, 1:]):
            outside = (p < lo) | (p > hi)
            if np.any(outside):
                k = int(np.argmax(outside))
                raise ValueError(
                    f"{labels[i]}: {'xyz'[k]}={p[k]:g} is outside the pool interior "
                    f"({box()}: bounds minus a {margin_m:g} m margin)"
                )
        if np.linalg.norm(wp[-1, 1:] - wp[0, 1:]) > _CLOSURE_TOL_M:
            raise ValueError(
                f"{labels[-1]}: path is not closed: the last waypoint {wp[-1, 1:].tolist()} "
                f"must repeat the first {wp[0, 1:].tolist()} (its t is the end of the period)"
            )

        path = cls(wp)
        pos, vel, seg = path._dense_samples()
        speed = np.linalg.norm(vel, axis=1)
        tol = 1e-9
        fast = speed > max_speed + tol
        if np.any(fast):
            j = int(seg[np.argmax(speed)])
            raise ValueError(
                f"{labels[j]}: interpolated speed reaches {speed.max():.3f} m/s on the segment "
                f"from this row to the next (t={wp[j, 0]:g}..{wp[j + 1, 0]:g} s), above the "
                f"limit {max_speed:g} m/s; spread the waypoints' times"
            )
        outside = np.any((pos < lo - tol) | (pos > hi + tol), axis=1)
        if np.any(outside):
            j = int(seg[np.argmax(outside)])
            raise ValueError(
                f"{labels[j]}: the curve after this row leaves the pool interior ({box()})"
            )
        return path

    # -- evaluation --------------------------------------------------------------------------

    @property
    def period(self) -> float:
        """Duration of one loop, seconds."""
        return float(self._t[-1] - self._t[0])

    @property
    def waypoints(self) -> np.ndarray:
        """(n, 4) read-only waypoints [t, x, y, z] (s, m, world frame); the last closes the loop."""
        return self._wp

    def _locate(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        scalar = np.ndim(t) == 0
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        local = np.mod(tt - self._t[0], self.period) + self._t[0]
        seg = np.clip(np.searchsorted(self._t, local, side="right") - 1, 0, len(self._t) - 2)
        return local, seg, scalar

    def _eval(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        local, seg, scalar = self._locate(t)
        h = self._t[seg + 1] - self._t[seg]
        s = (local - self._t[seg]) / h
        pos, vel = _hermite(s, h, self._p[seg], self._p[seg + 1], self._m[seg], self._m[seg + 1])
        return pos, vel, scalar

    def position(self, t: float | np.ndarray) -> np.ndarray:
        """Target position, world frame, metres: (3,) for scalar t, (N, 3) for (N,) times (s)."""
        pos, _, scalar = self._eval(t)
        return pos[0] if scalar else pos

    def velocity(self, t: float | np.ndarray) -> np.ndarray:
        """Target velocity, world frame, m/s: (3,) for scalar t, (N, 3) for (N,) times (s)."""
        _, vel, scalar = self._eval(t)
        return vel[0] if scalar else vel

    def speed(self, t: float | np.ndarray) -> float | np.ndarray:
        """Target speed, m/s, at time(s) t (s)."""
        v = self.velocity(t)
        return float(np.linalg.norm(v)) if v.ndim == 1 else np.linalg.norm(v, axis=1)

    def _dense_samples(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities and segment index at ``_SAMPLES_PER_SEGMENT + 1`` per segment."""
        n_seg = len(self._t) - 1
        s = np.linspace(0.0, 1.0, _SAMPLES_PER_SEGMENT + 1)
        seg = np.repeat(np.arange(n_seg), len(s))
        ss = np.tile(s, n_seg)
        h = self._t[seg + 1] - self._t[seg]
        pos, vel = _hermite(ss, h, self._p[seg], self._p[seg + 1], self._m[seg], self._m[seg + 1])
        return pos, vel, seg

    def speed_range(self) -> tuple[float, float]:
        """(min, max) speed along the densely sampled curve, m/s."""
        _, vel, _ = self._dense_samples()
        speed = np.linalg.norm(vel, axis=1)
        return float(speed.min()), float(speed.max())


#: Names of the shipped paths.
SHIPPED_PATHS = ("default", "holdout", "walls", "walls-holdout")


def shipped_path_file(name: str = "default") -> Path:
    """Path of a CSV shipped in ``odin_mj/data/paths`` (one of ``SHIPPED_PATHS``)."""
    if name not in SHIPPED_PATHS:
        raise ValueError(f"no shipped path {name!r}; shipped: {', '.join(SHIPPED_PATHS)}")
    return PATHS_DIR / f"{name}.csv"


def load_shipped_path(name: str = "default") -> TargetPath:
    """Load and validate a shipped path by name (one of ``SHIPPED_PATHS``)."""
    return TargetPath.from_csv(shipped_path_file(name))


def training_path(dof: str):
    """The target's path for training one DOF: along that DOF only, 0-0.2 m/s, looped.

    In the body frame of a vehicle heading world +y: body x = world y, body y = world -x, body
    z = world z. The vehicle starts 5 m behind the target at (0, 2, -4).
    """
    if dof == "all":
        return load_shipped_path("default")
    # Displacements along the DOF (m) at times (s): dwells give speed 0, ramps up to ~0.18 m/s.
    profile = [
        (0, 0.0),
        (10, 0.0),
        (40, 4.0),
        (48, 4.0),
        (78, 1.0),
        (85, 1.0),
        (115, -2.0),
        (122, -2.0),
        (150, 0.5),
        (160, 0.5),
        (185, 0.0),
    ]
    axis = {
        "x": np.array([0.0, 1.0, 0.0]),
        "y": np.array([-1.0, 0.0, 0.0]),
        "z": np.array([0.0, 0.0, -0.5]),
    }[dof]
    start = np.array([0.0, 2.0, -4.0])
    rows = [[t, *(start + s * axis)] for t, s in profile]
    return TargetPath.from_waypoints(np.array(rows))
