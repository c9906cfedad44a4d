"""Sonar codification for the obstacle-avoidance behavior (paper section IV, Table I).

Plain NumPy: the simulator layer reads its rangefinders, converts MuJoCo's -1 ("no hit") to
``np.inf`` and passes ranges, transducer origins and beam axes here, all in the body frame
(x forward along the camera axis, y left, z up; metres).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from odin_mj.sim.values import frozen_array as _frozen

#: Table I codifies the obstacle centre in [-4, 4] m: returns beyond this are "nothing there".
OBSTACLE_RANGE_M = 4.0
#: A beam counts toward an axis when its unit direction has at least this component along it
#: (cos 41 deg): the six axis beams only. The 45-degree beams then feed the activation (the
#: nearest return) but no axis: counted toward x, a side wall met by the front-left beam reads
#: as an obstacle ahead, and in the mission the vehicle backed away from the target for as
#: long as it ran along that wall (measured on the path now shipped as walls-holdout).
AXIS_COMPONENT_MIN = 0.75
#: ``diagonals`` choices of ``SonarGeometry.obstacle_states``: "activation" (Table I as built:
#: a 45-degree beam feeds the activation, no axis) or "unexplained" (a 45-degree return that no
#: neighbouring axis beam explains as one wall also enters both axes it looks along).
DIAGONAL_RULES = ("activation", "unexplained")
#: A beam looks along an axis for the "unexplained" rule when its direction has at least this
#: component along it (cos 60 deg): the 45-degree beams on both of theirs.
DIAGONAL_COMPONENT_MIN = 0.5
#: A diagonal return p and an axis beam's return q along the diagonal's other axis j are one
#: wall when p[j] / q[j] lies in this band: 1 / (1 + tan psi) for a wall turned by psi from
#: facing that beam, so |psi| up to about 32 degrees.
WALL_RATIO_BAND = (0.6, 2.4)
#: Distance over which the activation ramps from 0 to 1 (Table I's divisor of 3 m).
ACTIVATION_RAMP_M = 3.0
#: Table I's critic: an obstacle farther than this along an axis scores +1 (safe), m.
SAFE_DISTANCE_M = 3.2
#: Table I's critic: one nearer than this scores -1 (danger); in between 0, m.
DANGER_DISTANCE_M = 1.6


@dataclass(frozen=True, eq=False)  # eq=False: element-wise array comparison is not a bool
class ObstacleState:
    """Input of the obstacle-avoidance behavior (Table I), body frame.

    Attributes:
        centre: (3,) codified obstacle centre (x_o, y_o, z_o), metres, each in
            [-max_range, max_range]; +max_range on an axis means nothing within range along it.
        axis_distance: (3,) ``abs(centre)``, metres: the per-DOF ``dist`` of Table I's critic.
        nearest_m: distance from the body origin to the nearest perceived return, metres;
            inf when nothing is perceived.
        activation: behavior activation in [0, 1], 1 when an obstacle is very close.
        n_returns: number of beams with a return within range.
    """

    centre: np.ndarray
    axis_distance: np.ndarray
    nearest_m: float
    activation: float
    n_returns: int


def obstacle_state(
    ranges: np.ndarray,
    origins_body: np.ndarray,
    directions_body: np.ndarray,
    max_range: float = OBSTACLE_RANGE_M,
    per_side: bool = True,
    diagonals: str = "activation",
) -> ObstacleState:
    """Codify one sonar scan as Table I's obstacle centre and activation.

    Each beam i with ``range_i <= max_range`` gives a point ``p_i = origin_i + range_i dir_i``
    (body frame, metres). A plain gravity centre of all points would put an axis with no
    obstacle along it near 0, which Table I's per-axis critic (``dist = abs(x_o)`` etc.) reads as
    "very close" and would punish that DOF for something it cannot fix. So the centre is
    computed per axis k, from the points of the beams that look substantially along k
    (``|dir_i[k]| >= AXIS_COMPONENT_MIN``, the six axis beams):

    * ``per_side=True`` (default): those beams are split by the sign of ``dir_i[k]``; each side's
      coordinate is the mean of its ``p_i[k]``, and the axis takes the side nearer the vehicle
      (smaller magnitude, sign kept so the behavior knows which way the obstacle is; the
      positive side on a tie). A plain mean over both sides would cancel again: a wall
      straight ahead is hit by the two 45-degree beams at y = +d and y = -d, whose mean y = 0
      would flag the y DOF "very close".
    * ``per_side=False``: the mean of ``p_i[k]`` over all those beams (the simpler per-axis
      mean, which has that cancellation).

    An axis with no such return gets ``+max_range`` (nothing within range along it). The centre
    is clipped to [-max_range, max_range].

    Activation. Section IV says the activation "is proportional to the proximity of obstacles"
    and is 1 "when obstacles are very close", whereas Table I writes ``act = dist / 3`` capped
    at 1, which would grow with distance and give full control to the avoidance behavior when
    nothing is near. The text's meaning is implemented:
    ``act = clip((max_range - d) / 3, 0, 1)`` with d the distance from the body origin to the
    nearest return, and ``act = 0`` when nothing is perceived. It is 1 within 1 m of the centre
    (0.7 m from the hull) and 0 at ``max_range``.

    Args:
        ranges: (N,) range of each transducer along its beam, metres; ``np.inf`` = no return.
        origins_body: (N, 3) transducer positions, body frame, metres (on the hull surface).
        directions_body: (N, 3) unit beam axes, body frame.
        max_range: returns beyond this are ignored, metres (Table I: 4 m).
        per_side: split each axis's beams by side (see above).
        diagonals: "activation" (the above) or "unexplained" (``SonarGeometry
            .obstacle_states``).

    Returns:
        The codified ``ObstacleState``.
    """
    r = np.asarray(ranges, dtype=float)
    if r.ndim != 1:
        raise ValueError(f"ranges must be 1-D (one per transducer), got shape {r.shape}")
    return obstacle_states(r[None], origins_body, directions_body, max_range, per_side, diagonals)[
        0
    ]


#: A side of an axis with this many candidate beams or more has its mean summed by numpy's
#: pairwise order (``.mean()`` of 8 values or more adds them in blocks, not one after another);
#: below it, numpy's order is the sequential one ``SonarGeometry`` accumulates in.
PAIRWISE_SUM_MIN = 8


class SonarGeometry:
    """A sonar ring's beam geometry, checked once, and Table I's codification of its scans.

    The geometry is the same for every scan of one model (the transducer sites), so what
    depends on it alone is worked out here once: the checks (finite origins, unit beam axes)
    and, per axis and side, which beams look along it. ``obstacle_states`` then codifies any
    number of scans (one row a vehicle) in one vectorised pass that gives every row the same
    bits as ``obstacle_state`` of that scan.
    """

    def __init__(self, origins_body: np.ndarray, directions_body: np.ndarray) -> None:
        """Args:
        origins_body: (B, 3) transducer positions, body frame, metres.
        directions_body: (B, 3) unit beam axes, body frame.
        """
        o = np.asarray(origins_body, dtype=float)
        d = np.asarray(directions_body, dtype=float)
        if o.ndim != 2 or o.shape[1] != 3 or d.shape != o.shape:
            raise ValueError(
                f"origins and directions must have one shape (B, 3), got {o.shape} and {d.shape}"
            )
        if not (np.all(np.isfinite(o)) and np.all(np.isfinite(d))):
            raise ValueError("origins and directions must be finite")
        norms = np.linalg.norm(d, axis=1)
        if np.any(np.abs(norms - 1.0) > 1e-6):
            raise ValueError(f"directions must be unit vectors, got norms {norms}")
        self.origins_body = _frozen(o)
        self.directions_body = _frozen(d)
        #: Equal for equal geometries: scans of one key can be codified together.
        self.key = (o.shape, self.origins_body.tobytes(), self.directions_body.tobytes())
        self._groups = {True: self._beam_groups(True), False: self._beam_groups(False)}

    @property
    def n_beams(self) -> int:
        """Number of transducers (B)."""
        return self.origins_body.shape[0]

    def _beam_groups(self, per_side: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, list]:
        """The beams each centre coordinate averages: per side, the groups (+x, +y, +z, -x,
        -y, -z); else (x, y, z). Returns (beam index (G, m), present (G, m), axis (G,), the
        groups of ``PAIRWISE_SUM_MIN`` beams or more), each group's beams in beam order (the
        order a boolean selection gives), padded to m."""
        d = self.directions_body
        if per_side:
            masks = [sign * d[:, k] >= AXIS_COMPONENT_MIN for sign in (1.0, -1.0) for k in range(3)]
        else:
            masks = [np.abs(d[:, k]) >= AXIS_COMPONENT_MIN for k in range(3)]
        members = [np.flatnonzero(mask) for mask in masks]
        m = max(1, max(len(beams) for beams in members))
        index = np.zeros((len(members), m), dtype=np.intp)
        present = np.zeros((len(members), m), dtype=bool)
        for g, beams in enumerate(members):
            index[g, : len(beams)] = beams
            present[g, : len(beams)] = True
        axes = np.array([g % 3 for g in range(len(members))], dtype=np.intp)
        large = [g for g, beams in enumerate(members) if len(beams) >= PAIRWISE_SUM_MIN]
        return index, present, axes, large

    def _with_diagonals(
        self, centre: np.ndarray, points: np.ndarray, valid: np.ndarray
    ) -> np.ndarray:
        """``centre`` ((N, 3)) with the unexplained diagonal returns entered
        (``obstacle_states``' ``diagonals="unexplained"``)."""
        d = self.directions_body
        out = centre.copy()
        low, high = WALL_RATIO_BAND
        for i in np.flatnonzero(np.all(np.abs(d) < AXIS_COMPONENT_MIN, axis=1)):
            along = [k for k in range(3) if abs(d[i, k]) >= DIAGONAL_COMPONENT_MIN]
            if len(along) < 2:
                continue
            p = points[:, i]
            explained = np.zeros(len(out), dtype=bool)
            for j in along:
                side = np.sign(d[i, j])
                for b in np.flatnonzero(side * d[:, j] >= AXIS_COMPONENT_MIN):
                    with np.errstate(divide="ignore", invalid="ignore"):
                        ratio = p[:, j] / points[:, b, j]
                    explained |= valid[:, b] & (ratio >= low) & (ratio <= high)
            for k in along:
                enter = valid[:, i] & ~explained & (np.abs(p[:, k]) < np.abs(out[:, k]))
                out[:, k] = np.where(enter, p[:, k], out[:, k])
        return out

    def obstacle_states(
        self,
        ranges: np.ndarray,
        max_range: float = OBSTACLE_RANGE_M,
        per_side: bool = True,
        diagonals: str = "activation",
    ) -> list[ObstacleState]:
        """``obstacle_state`` of every row of ``ranges`` ((N, B) metres, inf = no return), in
        one pass over the scan axis: the same bits as the scans one at a time.

        Each coordinate's mean adds its points in the order numpy's ``.mean()`` of the selected
        points adds them (from 0.0, one after another, in beam order, for fewer than
        ``PAIRWISE_SUM_MIN`` points: tests/test_batch_perception.py pins it on random scans);
        a side with that many candidate beams or more is averaged by ``.mean()`` itself.

        ``diagonals="unexplained"`` (not Table I's; docs/obstacles.md): a return of a beam that
        looks along no axis alone (the 45-degree beams) enters the centre of each axis k it
        looks along (``DIAGONAL_COMPONENT_MIN``), as the coordinate p[k] of its point when that
        is nearer than the axis's own, unless it is explained as one wall with an axis beam on
        the diagonal's side of one of those axes j (that beam's return q with p[j] / q[j] in
        ``WALL_RATIO_BAND``): then it enters none, and a wall the axis beams see is codified as
        built; a pillar at 45 degrees, which no axis beam sees, is ahead and to the side.
        """
        if diagonals not in DIAGONAL_RULES:
            raise ValueError(f"diagonals must be one of {DIAGONAL_RULES}, got {diagonals!r}")
        if not max_range > 0.0:
            raise ValueError(f"max_range must be positive, got {max_range}")
        r = np.asarray(ranges, dtype=float)
        if r.ndim != 2 or r.shape[1] != self.n_beams:
            raise ValueError(
                f"ranges must have shape (scans, {self.n_beams}) (one per transducer), got "
                f"shape {r.shape}"
            )
        if not np.all(r >= 0.0):  # NaN fails this too
            raise ValueError(f"ranges must be >= 0 or inf (no return), got {r}")
        valid = r <= max_range
        points = self.origins_body + np.where(valid, r, 0.0)[:, :, None] * self.directions_body
        index, present, axes, large = self._groups[per_side]
        total = np.zeros((r.shape[0], len(axes)))
        count = np.zeros((r.shape[0], len(axes)), dtype=np.intp)
        for j in range(index.shape[1]):
            beams = index[:, j]
            chosen = valid[:, beams] & present[:, j]
            total = np.where(chosen, total + points[:, beams, axes], total)
            count += chosen
        mean = total / np.maximum(count, 1)
        for g in large:
            beams = index[g, present[g]]
            for n in np.flatnonzero(count[:, g] >= PAIRWISE_SUM_MIN):
                mean[n, g] = points[n, beams, axes[g]][valid[n, beams]].mean()
        seen = count > 0
        far = float(max_range)
        if per_side:
            plus, minus = mean[:, :3], mean[:, 3:]
            # The side nearer the vehicle, the positive one on a tie.
            both = np.where(np.abs(minus) < np.abs(plus), minus, plus)
            one = np.where(seen[:, :3], plus, np.where(seen[:, 3:], minus, far))
            centre = np.where(seen[:, :3] & seen[:, 3:], both, one)
        else:
            centre = np.where(seen, mean, far)
        if diagonals == "unexplained":
            centre = self._with_diagonals(centre, points, valid)
        centre = np.clip(centre, -max_range, max_range)
        distance = np.abs(centre)
        centre.setflags(write=False)
        distance.setflags(write=False)
        # |p|, its squares added x, y, z in turn as np.linalg.norm adds them.
        square = points * points
        norms = np.sqrt(square[:, :, 0] + square[:, :, 1] + square[:, :, 2])
        nearest = np.min(np.where(valid, norms, np.inf), axis=1, initial=np.inf)
        ramp = np.clip((max_range - nearest) / ACTIVATION_RAMP_M, 0.0, 1.0)
        activation = np.where(np.isfinite(nearest), ramp, 0.0)
        rows = zip(
            nearest.tolist(),
            activation.tolist(),
            np.count_nonzero(valid, axis=1).tolist(),
            strict=True,
        )
        return [
            ObstacleState(centre[n], distance[n], near, act, returns)
            for n, (near, act, returns) in enumerate(rows)
        ]


def obstacle_states(
    ranges: np.ndarray,
    origins_body: np.ndarray,
    directions_body: np.ndarray,
    max_range: float = OBSTACLE_RANGE_M,
    per_side: bool = True,
    diagonals: str = "activation",
) -> list[ObstacleState]:
    """``obstacle_state`` of each row of ``ranges`` ((N, B), one scan a row) on one beam
    geometry, in one vectorised pass (``SonarGeometry.obstacle_states``): the same bits as
    ``[obstacle_state(r, origins_body, directions_body, max_range, per_side) for r in
    ranges]``."""
    o = np.asarray(origins_body, dtype=float)
    d = np.asarray(directions_body, dtype=float)
    geometry = _geometry(o.shape, d.shape, o.tobytes(), d.tobytes())
    return geometry.obstacle_states(ranges, max_range, per_side, diagonals)


@functools.lru_cache(maxsize=16)
def _geometry(
    origins_shape: tuple[int, ...],
    directions_shape: tuple[int, ...],
    origins: bytes,
    directions: bytes,
) -> SonarGeometry:
    """One ``SonarGeometry`` per geometry seen (a model has one): a scan at a time is not
    checked and grouped again every call."""
    return SonarGeometry(
        np.frombuffer(origins).reshape(origins_shape),
        np.frombuffer(directions).reshape(directions_shape),
    )


class SonarNoise:
    """Optional range noise and dropouts for sonar returns; off unless applied.

    Gaussian noise of ``sigma_m`` is added to each finite range (clipped at 0), and each beam is
    independently dropped (read as no return, ``np.inf``) with probability ``dropout_prob``.
    Every call draws the same number of random values whatever the ranges, so a seeded
    generator gives the same noise sequence for the same number of calls.
    """

    def __init__(
        self,
        sigma_m: float = 0.05,
        dropout_prob: float = 0.02,
        rng: np.random.Generator | None = None,
    ) -> None:
        """Args:
        sigma_m: standard deviation of the range noise, metres.
        dropout_prob: probability that a beam returns nothing, in [0, 1].
        rng: random generator; a fresh unseeded one when None (not reproducible).
        """
        if sigma_m < 0.0:
            raise ValueError(f"sigma_m must be non-negative, got {sigma_m}")
        if not 0.0 <= dropout_prob <= 1.0:
            raise ValueError(f"dropout_prob must be in [0, 1], got {dropout_prob}")
        self.sigma_m = float(sigma_m)
        self.dropout_prob = float(dropout_prob)
        self.rng = rng if rng is not None else np.random.default_rng()

    def apply(self, ranges: np.ndarray) -> np.ndarray:
        """Noisy copy of ``ranges`` ((N,) metres, inf = no return)."""
        r = np.asarray(ranges, dtype=float)
        noise = self.rng.normal(0.0, 1.0, size=r.shape) * self.sigma_m
        dropped = self.rng.random(size=r.shape) < self.dropout_prob
        noisy = np.where(np.isfinite(r), np.maximum(r + noise, 0.0), r)
        return np.where(dropped, np.inf, noisy)
