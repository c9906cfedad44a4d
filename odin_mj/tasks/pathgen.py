"""Random closed target paths made from the pool's own geometry, inside the paper's envelope.

The paper's mission (section V, Figs. 13-15): a target moving at 0-0.2 m/s along a closed 3D
path, followed from 5 m behind, which takes ODIN toward a side wall and toward the floor of the
pool, where obstacle avoidance takes partial control. Every generated path is such a loop:

1. It starts (and ends) ``ahead_m`` = 5 m ahead of ODIN's start pose, along its heading: the
   model's ``neutral`` keyframe (position and heading read from the model), so the follower
   begins at rest behind it (``FollowTask``), and dwells there for ``start_dwell_s``.
2. It wanders through free water (``free_waypoints`` random points per leg) and swings once
   toward a side wall (the left or the right one, at random: the walls across ODIN's body y
   axis) to ``wall_distance_m`` from it, and once toward the floor to ``floor_distance_m``
   above it, in random order, with a dwell of ``swing_dwell_s`` at each, then comes back.
   At each swing it may travel along the face before leaving: ``wall_traverse_m`` up or down
   the wall, ``floor_traverse_m`` sideways over the floor, dwelling again at the end. That is
   where the paper's node is weakest: with obstacle avoidance partly active, target following
   is weighted down on every axis, so the follower falls behind a target moving along the
   face. A swing's position along its face (and its traverse) keeps ``along_face_margin_m``
   from the other face, so it may come near a corner. Distances are from the target's centre
   to the wall's (floor's) face; the closest approach of the whole curve to each face is its
   swing's (checked on the interpolated curve).
3. Free water is where the follower, 5 m behind at the same lateral position and depth, has
   more than Table I's safe distance (3.2 m) of hull clearance from the side walls and the
   floor: the target's centre ``free_margin_m`` = 3.5 m from them (hull radius 0.3 m), and
   ``surface_margin_m`` below the water surface (z = 0, which the sonars do not see).
   Along ODIN's heading the target stays within ``forward_range_m`` of the start.
4. Each leg is covered at a speed drawn from ``leg_speed_mps``; the segments of the
   interpolated curve (``TargetPath``'s periodic Catmull-Rom) faster than ``max_speed_mps`` =
   0.2 m/s anywhere (section V) are then slowed, one by one. Paths whose period falls outside
   ``period_s``, or whose curve overshoots the stated approach ranges, are drawn again.

The pool comes from the model (``PoolGeometry.from_physics``): the interior box from the pool
geoms' positions and sizes (``names.POOL_GEOMS``: the floor plane and the four wall boxes), the
water surface at z = 0 (the world frame's definition), the start pose from the keyframe. So a
pool of another size gives paths that fit it. Every path is validated with ``TargetPath``
(closed, inside the pool less the target's radius, within the speed limit).

Generation is seeded: path ``i`` of seed ``s`` comes from ``numpy.random.default_rng([s, i])``,
the same whatever the number of paths asked for. ``odin-mj paths --random N --seed S --out DIR``
writes each as a ``t,x,y,z`` CSV (the shipped format, ``odin_mj/data/paths``, ``path_csv``)
with an overview figure; ``odin-mj benchmark --paths random:N`` uses the same generator (its
module names the tuning and the reporting seeds). Writing the files is the apps layer's
(``odin_mj.apps.paths_cmd``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import mujoco
import numpy as np

from odin_mj.perception.camera import FOLLOW_DISTANCE_M
from odin_mj.sim import limits, names
from odin_mj.sim.limits import check_int
from odin_mj.sim.physics import OdinPhysics
from odin_mj.sim.pool import interior_box
from odin_mj.tasks.paths import HEADER, TARGET_RADIUS_M, TargetPath

__all__ = [
    "GeneratedPath",
    "PathGenConfig",
    "PoolGeometry",
    "generate_path",
    "generate_paths",
    "path_csv",
]

#: Attempts at drawing one path before giving up (a config whose envelope cannot be met).
MAX_ATTEMPTS = 200
#: Samples per second of period when checking a curve's approach distances.
_CHECK_RATE_HZ = 10.0


@dataclass(frozen=True)
class PathGenConfig:
    """The envelope of the generated paths (module docstring); distances m, times s, m/s."""

    #: Start this far ahead of ODIN's start pose along its heading (section IV: 5 m).
    ahead_m: float = FOLLOW_DISTANCE_M
    #: Target centre to the side wall's face at the wall swing.
    wall_distance_m: tuple[float, float] = (1.0, 1.8)
    #: Target centre above the floor at the floor swing.
    floor_distance_m: tuple[float, float] = (0.8, 1.5)
    #: The target's top speed (section V: 0-0.2 m/s).
    max_speed_mps: float = 0.2
    #: Speed along each leg: a leg longer than ``leg_piece_m`` is split into equal collinear
    #: pieces, so that the curve holds the speed along it (one cubic piece between two stops
    #: would peak at 1.5x its mean); a piece next to a stop is given 4/3 of its time, since
    #: it would peak at 4/3 of its mean.
    leg_speed_mps: tuple[float, float] = (0.1, 0.2)
    leg_piece_m: float = 1.5
    #: Travel along the face at a swing: vertically along the wall, sideways over the floor.
    wall_traverse_m: tuple[float, float] = (0.0, 3.0)
    floor_traverse_m: tuple[float, float] = (0.0, 8.0)
    #: Dwell at each swing (and at the end of its traverse) and at the start.
    swing_dwell_s: tuple[float, float] = (3.0, 10.0)
    start_dwell_s: tuple[float, float] = (0.0, 8.0)
    #: Accepted loop durations.
    period_s: tuple[float, float] = (180.0, 400.0)
    #: Free water: target centre this far from the side walls and the floor (3.2 m hull
    #: clearance, Table I's safe distance, plus the 0.3 m hull radius) ...
    free_margin_m: float = 3.5
    #: ... and this far below the surface.
    surface_margin_m: float = 1.5
    #: The target's offset from the start along ODIN's heading (keeps the follower and the
    #: target clear of the front and back walls).
    forward_range_m: tuple[float, float] = (-2.0, 3.0)
    #: At a swing, the coordinate along the face (the depth at a wall, the lateral position
    #: over the floor) keeps this far from the other face (the floor, the side walls), traverse
    #: included: 3.5 m (``free_margin_m``) would be one face at a time; 2 m lets a swing come
    #: near a corner (within obstacle avoidance's reach of both faces), still farther from the
    #: other face than the approach ranges, so the closest approach to each face is its swing.
    along_face_margin_m: float = 2.0
    #: Free-water waypoints on each leg between the start and the swings (inclusive range).
    free_waypoints: tuple[int, int] = (1, 2)

    def __post_init__(self) -> None:
        for name in (
            "wall_distance_m",
            "floor_distance_m",
            "wall_traverse_m",
            "floor_traverse_m",
            "leg_speed_mps",
            "swing_dwell_s",
            "start_dwell_s",
            "period_s",
            "forward_range_m",
            "free_waypoints",
        ):
            low, high = getattr(self, name)
            if not low <= high:
                raise ValueError(f"{name} must be (low, high) with low <= high, got {(low, high)}")
        if self.wall_distance_m[0] < TARGET_RADIUS_M or self.floor_distance_m[0] < TARGET_RADIUS_M:
            raise ValueError(f"approach distances must be >= the target radius {TARGET_RADIUS_M} m")
        if not (self.leg_speed_mps[0] > 0 and self.max_speed_mps > 0):
            raise ValueError("speeds must be positive")
        if self.along_face_margin_m <= max(self.wall_distance_m[1], self.floor_distance_m[1]):
            raise ValueError("along_face_margin_m must exceed the approach ranges' upper ends")
        if self.free_waypoints[0] < 0:
            raise ValueError("free_waypoints must be >= 0")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class PoolGeometry:
    """The pool as the model has it (world frame, m): interior box and ODIN's start pose."""

    low: tuple[float, float, float]  #: interior x_min, y_min, z_min (the floor)
    high: tuple[float, float, float]  #: interior x_max, y_max, z_max (the surface)
    start_position: tuple[float, float, float]  #: ODIN's hull centre at the neutral keyframe
    heading: tuple[float, float, float]  #: unit body x axis (the camera's) in the world then
    lateral_axis: int  #: world axis along ODIN's body y: the side walls are across it
    forward_axis: int  #: world axis along ODIN's heading

    @property
    def bounds(self) -> tuple[tuple[float, float], ...]:
        """((x_min, x_max), (y_min, y_max), (z_min, z_max)), ``TargetPath``'s format."""
        return tuple(zip(self.low, self.high, strict=True))

    @classmethod
    def from_physics(cls, physics: OdinPhysics) -> PoolGeometry:
        """Read the interior from the pool geoms and the start pose from the keyframe."""
        m, d = physics.model.ptr, physics.data.ptr
        low, high = interior_box(m, d)  # an edited model's geoms as they are
        key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, names.NEUTRAL_KEY)
        if key < 0:
            raise ValueError(f"keyframe {names.NEUTRAL_KEY!r} missing from the model")
        qpos = m.key_qpos[key]
        # The navigation state's layout (OdinPhysics.position_world / orientation_world):
        # three world-axis slides, then the attitude quaternion.
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, qpos[3:7] / np.linalg.norm(qpos[3:7]))
        rot = rot.reshape(3, 3)
        heading = rot[:, 0]
        return cls(
            low=tuple(float(v) for v in low),
            high=tuple(float(v) for v in high),
            start_position=tuple(float(v) for v in qpos[0:3]),
            heading=tuple(float(v) for v in heading),
            lateral_axis=int(np.argmax(np.abs(rot[:, 1]))),
            forward_axis=int(np.argmax(np.abs(heading))),
        )

    @classmethod
    def from_model(cls, path: str | Path = names.POOL_XML) -> PoolGeometry:
        """The geometry of the pool scene at ``path`` (default models/pool.xml)."""
        return cls.from_physics(OdinPhysics.from_pool(path))

    def start(self, ahead_m: float = FOLLOW_DISTANCE_M) -> np.ndarray:
        """The target's start: ``ahead_m`` ahead of ODIN's start pose along its heading."""
        return np.asarray(self.start_position) + ahead_m * np.asarray(self.heading)


@dataclass(frozen=True)
class GeneratedPath:
    """One generated loop and how it was drawn."""

    path: TargetPath
    seed: int
    index: int
    wall_side: int  #: +1: the wall at the lateral axis' maximum (x = +8: ODIN's right), -1
    wall_distance_m: float  #: target centre to that wall's face at the swing
    floor_distance_m: float  #: target centre above the floor at the swing
    order: str  #: "wall-floor" or "floor-wall"

    @property
    def name(self) -> str:
        return f"random-s{self.seed}-{self.index:03d}"

    def summary(self) -> dict:
        lo, hi = self.path.speed_range()
        return {
            "name": self.name,
            "seed": self.seed,
            "index": self.index,
            "period_s": self.path.period,
            "waypoints": len(self.path.waypoints),
            "wall_side": self.wall_side,
            "wall_distance_m": self.wall_distance_m,
            "floor_distance_m": self.floor_distance_m,
            "order": self.order,
            "speed_mps": [lo, hi],
        }


def _free_box(geometry: PoolGeometry, config: PathGenConfig, start: np.ndarray) -> np.ndarray:
    """(2, 3) low/high of the free water the target may wander in (module docstring)."""
    low, high = np.array(geometry.low), np.array(geometry.high)
    lat, fwd = geometry.lateral_axis, geometry.forward_axis
    box = np.stack([low.copy(), high.copy()])
    box[0, lat], box[1, lat] = low[lat] + config.free_margin_m, high[lat] - config.free_margin_m
    box[0, 2], box[1, 2] = low[2] + config.free_margin_m, high[2] - config.surface_margin_m
    box[0, fwd] = start[fwd] + config.forward_range_m[0]
    box[1, fwd] = start[fwd] + config.forward_range_m[1]
    if np.any(box[0] > box[1]) or np.any(start < box[0] - 1e-9) or np.any(start > box[1] + 1e-9):
        raise ValueError(
            f"the pool {geometry.bounds} leaves no free water around the start {start.tolist()} "
            f"for margins {config.free_margin_m} m / {config.surface_margin_m} m"
        )
    return box


def _draw(
    rng: np.random.Generator, geometry: PoolGeometry, config: PathGenConfig
) -> tuple[np.ndarray, int, float, float, str]:
    """One candidate: waypoints (n, 4) and its swing parameters (not yet checked)."""
    start = geometry.start(config.ahead_m)
    free = _free_box(geometry, config, start)
    low, high = np.array(geometry.low), np.array(geometry.high)
    lat = geometry.lateral_axis

    def free_point() -> np.ndarray:
        return rng.uniform(free[0], free[1])

    side = int(rng.choice([-1, 1]))
    wall_d = float(rng.uniform(*config.wall_distance_m))
    floor_d = float(rng.uniform(*config.floor_distance_m))
    # The band along each face a swing may use (the depth at a wall, the lateral position over
    # the floor): ``along_face_margin_m`` from the other faces, the surface margin kept.
    band = free.copy()
    band[0, 2] = low[2] + config.along_face_margin_m
    band[0, lat] = low[lat] + config.along_face_margin_m
    band[1, lat] = high[lat] - config.along_face_margin_m
    wall = free_point()
    wall[2] = rng.uniform(band[0, 2], band[1, 2])
    wall[lat] = high[lat] - wall_d if side > 0 else low[lat] + wall_d
    floor = free_point()
    floor[lat] = rng.uniform(band[0, lat], band[1, lat])
    floor[2] = low[2] + floor_d

    def traverse(point: np.ndarray, axis: int, span: tuple[float, float]) -> np.ndarray:
        # Along the face, within its band, in a random direction.
        end = point.copy()
        length = float(rng.uniform(*span)) * float(rng.choice([-1.0, 1.0]))
        end[axis] = float(np.clip(point[axis] + length, band[0, axis], band[1, axis]))
        return end

    swings = [
        ("wall", [wall, traverse(wall, 2, config.wall_traverse_m)]),
        ("floor", [floor, traverse(floor, lat, config.floor_traverse_m)]),
    ]
    if rng.random() < 0.5:
        swings.reverse()
    order = "-".join(s for s, _ in swings)

    # Points in order, a dwell marked by repeating a point.
    points: list[np.ndarray] = [start]
    dwells: list[float] = [float(rng.uniform(*config.start_dwell_s))]
    for _, swing in swings:
        for _ in range(int(rng.integers(config.free_waypoints[0], config.free_waypoints[1] + 1))):
            points.append(free_point())
            dwells.append(0.0)
        for k, point in enumerate(swing):
            if k and np.linalg.norm(point - swing[k - 1]) < 0.05:
                continue  # no traverse
            points.append(point)
            dwells.append(float(rng.uniform(*config.swing_dwell_s)))
    for _ in range(int(rng.integers(config.free_waypoints[0], config.free_waypoints[1] + 1))):
        points.append(free_point())
        dwells.append(0.0)
    points.append(start)
    dwells.append(0.0)

    rows: list[list[float]] = []
    t = 0.0
    for i, (p, dwell) in enumerate(zip(points, dwells, strict=True)):
        if i > 0:
            leg = p - points[i - 1]
            length = float(np.linalg.norm(leg))
            speed = float(rng.uniform(*config.leg_speed_mps))
            pieces = max(1, int(np.ceil(length / config.leg_piece_m)))
            stretch = np.ones(pieces)  # each piece's time, in units of length / pieces / speed
            starts_stopped = dwells[i - 1] > 0
            ends_stopped = dwells[i] > 0 or i == len(points) - 1 and dwells[0] > 0
            if pieces == 1:
                stretch[0] = (
                    1.5
                    if starts_stopped and ends_stopped
                    else (4 / 3 if starts_stopped or ends_stopped else 1.0)
                )
            else:
                stretch[0] = 4 / 3 if starts_stopped else 1.0
                stretch[-1] = 4 / 3 if ends_stopped else 1.0
            piece_s = length / pieces / speed * stretch
            for k in range(1, pieces):
                rows.append([t + piece_s[:k].sum(), *(points[i - 1] + leg * k / pieces)])
            t += float(piece_s.sum())
        rows.append([t, *p])
        if dwell > 0 and i < len(points) - 1:
            t += dwell
            rows.append([t, *p])
    wp = np.array(rows)
    # mm and 10 ms: what the CSV holds is what was checked.
    wp[:, 0] = np.round(wp[:, 0], 2)
    wp[:, 1:] = np.round(wp[:, 1:], 3)
    wp[-1, 1:] = wp[0, 1:]
    return wp, side, wall_d, floor_d, order


def _segment_peaks(path: TargetPath) -> np.ndarray:
    """Peak speed (m/s) on each segment of ``path`` (between consecutive waypoints)."""
    t = path.waypoints[:, 0]
    s = np.linspace(0.0, 1.0, 41)
    times = t[:-1, None] + s[None, :] * np.diff(t)[:, None]
    return np.linalg.norm(path.velocity(times.ravel()), axis=1).reshape(times.shape).max(axis=1)


def _limit_speed(
    wp: np.ndarray, bounds: tuple[tuple[float, float], ...], max_speed: float
) -> np.ndarray:
    """Stretch the segments whose interpolated peak exceeds ``max_speed`` until none does.

    Only the offending segments are slowed (a corner or the piece next to a stop), so the rest
    of the loop keeps its speed; a segment's stretch changes its neighbours' tangents, hence the
    iteration. The last resort slows the whole loop, whose speed scales exactly as 1 / factor.
    """
    wp = wp.copy()
    for _ in range(30):
        path = TargetPath.from_waypoints(wp, bounds, TARGET_RADIUS_M, np.inf)
        peaks = _segment_peaks(path)
        if peaks.max() <= max_speed * 0.999:
            return wp
        factor = np.maximum(peaks / (max_speed * 0.995), 1.0)
        durations = np.diff(wp[:, 0]) * factor
        wp[1:, 0] = wp[0, 0] + np.round(np.cumsum(durations), 2)
    peak = TargetPath.from_waypoints(wp, bounds, TARGET_RADIUS_M, np.inf).speed_range()[1]
    wp[:, 0] = np.round(wp[:, 0] * peak / max_speed * 1.002, 2)
    return wp


def _approach_distances(path: TargetPath, geometry: PoolGeometry) -> tuple[float, float, float]:
    """Closest approach of the densely sampled curve to the right/left side walls and the
    floor (target centre to face, m): (to the wall at the lateral maximum, minimum, floor)."""
    n = max(200, int(path.period * _CHECK_RATE_HZ))
    pos = path.position(np.linspace(0.0, path.period, n, endpoint=False))
    lat = geometry.lateral_axis
    return (
        float(np.min(geometry.high[lat] - pos[:, lat])),
        float(np.min(pos[:, lat] - geometry.low[lat])),
        float(np.min(pos[:, 2] - geometry.low[2])),
    )


def generate_path(
    seed: int,
    index: int = 0,
    config: PathGenConfig | None = None,
    geometry: PoolGeometry | None = None,
) -> GeneratedPath:
    """Path ``index`` of ``seed``: drawn until it meets the envelope, then validated."""
    config = config or PathGenConfig()
    geometry = geometry or PoolGeometry.from_model()
    rng = np.random.default_rng([int(seed), int(index)])
    tol = 5e-3  # mm rounding of the waypoints
    for _ in range(MAX_ATTEMPTS):
        wp, side, wall_d, floor_d, order = _draw(rng, geometry, config)
        try:
            wp = _limit_speed(wp, geometry.bounds, config.max_speed_mps)
            if not config.period_s[0] <= wp[-1, 0] - wp[0, 0] <= config.period_s[1]:
                continue
            path = TargetPath.from_waypoints(
                wp, geometry.bounds, TARGET_RADIUS_M, config.max_speed_mps
            )
        except ValueError:
            continue  # e.g. the curve bulges out of the pool: draw again
        to_high, to_low, to_floor = _approach_distances(path, geometry)
        swing_wall, other_wall = (to_high, to_low) if side > 0 else (to_low, to_high)
        lo_w, hi_w = config.wall_distance_m
        lo_f, hi_f = config.floor_distance_m
        if not (lo_w - tol <= swing_wall <= hi_w + tol and lo_f - tol <= to_floor <= hi_f + tol):
            continue  # the curve overshot the swing point (or the draw missed the envelope)
        if other_wall <= hi_w:
            continue
        return GeneratedPath(path, int(seed), int(index), side, wall_d, floor_d, order)
    raise ValueError(
        f"no path met the envelope in {MAX_ATTEMPTS} draws (seed {seed}, index {index}); "
        "widen PathGenConfig's ranges"
    )


def generate_paths(
    n: int,
    seed: int,
    config: PathGenConfig | None = None,
    geometry: PoolGeometry | None = None,
) -> list[GeneratedPath]:
    """``n`` paths of ``seed`` (indices 0..n-1); ``n`` an integer in 1..``limits.PATHS``
    (TypeError for another type, ValueError outside), checked before the first is drawn."""
    check_int("the number of paths", n, 1, limits.PATHS)
    check_int("seed", seed, 0)
    geometry = geometry or PoolGeometry.from_model()
    return [generate_path(seed, i, config, geometry) for i in range(n)]


def path_csv(path: TargetPath) -> str:
    """The path as ``t,x,y,z`` CSV text (the shipped format)."""
    lines = [",".join(HEADER)]
    lines += [",".join(f"{v:.10g}" for v in row) for row in path.waypoints]
    return "\n".join(lines) + "\n"
