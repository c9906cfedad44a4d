"""Camera perception for the target-following behavior (paper section IV, Table II).

Everything here works on plain NumPy images and arrays; nothing imports MuJoCo, so the detector
can be tested on synthetic frames and reused on a real camera.

Frames and conventions
----------------------
* Body frame: x forward along the camera's optical axis, y left, z up (metres).
* Image: ``u`` is the column coordinate growing to the right, ``v`` the row coordinate growing
  downward, in pixels, origin at the top-left *corner* of the image. The pixel in row ``i`` and
  column ``j`` covers ``[j, j+1) x [i, i+1)``, so its centre is ``(j + 0.5, i + 0.5)``. With this
  convention the principal point of a MuJoCo camera (no ``principal`` attribute) is exactly
  ``(width / 2, height / 2)``.
* Camera: MuJoCo pinhole with vertical field of view ``fovy`` and square pixels, so the focal
  length is ``f = (height / 2) / tan(fovy / 2)`` pixels. ``u`` increasing is body -y and ``v``
  increasing is body -z.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import cv2
import numpy as np

from odin_mj.perception.restore import WaterRestoration
from odin_mj.sim.values import frozen_array as _frozen

#: Where the target should sit in the body frame: 5 m ahead on the optical axis (section IV).
#: Section IV: ODIN follows the target this far ahead along its body x axis (m).
FOLLOW_DISTANCE_M = 5.0
DESIRED_TARGET_POSITION_BODY = np.array([FOLLOW_DISTANCE_M, 0.0, 0.0])
DESIRED_TARGET_POSITION_BODY.setflags(write=False)

#: Table II: the position errors the behavior sees are codified in [-3, 3] m.
TARGET_ERROR_LIMIT_M = 3.0
#: Table II: the target velocity estimate is codified in [-0.3, 0.3] m/s.
TARGET_VELOCITY_LIMIT_MPS = 0.3


# --------------------------------------------------------------------------------------------
# Detection
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)  # eq=False: element-wise array comparison is not a bool
class Detection:
    """One detected target.

    Attributes:
        position_body: (3,) estimated target centre in the body frame, metres.
        pixel_area: area of the chosen blob after hole filling, pixels.
        centroid_px: (u, v) blob centroid in pixels, image convention of the module docstring
            (u right, v down, origin at the top-left corner, pixel centres at integer + 0.5).
        radius_px: on-axis equivalent apparent radius ``f tan(alpha)`` behind the range
            (area-based, or from the outline fit at the border; ``size_calibration`` applied),
            pixels.
        touches_border: True when the blob touches the image border (target partly out of view);
            its range is then less reliable (see ``TargetDetector``).
    """

    position_body: np.ndarray
    pixel_area: float
    centroid_px: tuple[float, float]
    radius_px: float = math.nan
    touches_border: bool = False

    @property
    def range_m(self) -> float:
        """Distance from the camera (body origin) to the target centre, metres."""
        return float(np.linalg.norm(self.position_body))


@dataclass(frozen=True)
class ColourConfig:
    """HSV thresholds of the target colour, in OpenCV's 8-bit HSV (H in [0, 180), S, V in [0, 255]).

    The defaults are for a red target (rgba about (0.9, 0.1, 0.1), with emission) on a blue-ish
    pool. Red straddles H = 0, so it needs two hue intervals; the upper one reaches down to 165
    because blue haze mixed into red pushes its hue toward magenta.

    Attributes:
        hue_ranges: inclusive (low, high) hue intervals; any number, each within [0, 179].
        min_saturation: pixels below are grey/white (specular highlights, pool walls).
        min_value: pixels below are too dark to trust (deep shadow).
        min_area_px: smallest blob accepted as the target, pixels; smaller ones are noise.
            A 0.25 m target at 8 m spans about 30 px at 160x120 and fovy 60 deg.
        close_kernel_px: side of the square kernel of a morphological closing that bridges
            one-pixel gaps (0 disables). Closing leaves a convex blob's size unchanged, unlike an
            opening, which would eat the few pixels of a distant target.
    """

    hue_ranges: tuple[tuple[int, int], ...] = ((0, 12), (165, 179))
    min_saturation: int = 90
    min_value: int = 40
    min_area_px: int = 4
    close_kernel_px: int = 3

    def __post_init__(self) -> None:
        if not self.hue_ranges:
            raise ValueError("hue_ranges must hold at least one (low, high) interval")
        for low, high in self.hue_ranges:
            if not (0 <= low <= high <= 179):
                raise ValueError(f"hue range ({low}, {high}) must satisfy 0 <= low <= high <= 179")
        for name in ("min_saturation", "min_value"):
            if not 0 <= getattr(self, name) <= 255:
                raise ValueError(f"{name} must be in [0, 255], got {getattr(self, name)}")
        if self.min_area_px < 1:
            raise ValueError(f"min_area_px must be >= 1, got {self.min_area_px}")
        if self.close_kernel_px < 0:
            raise ValueError(f"close_kernel_px must be >= 0, got {self.close_kernel_px}")


def _solve_cone(k: float, g: float) -> tuple[float, float]:
    """Half-angle and axis angle of a sphere's image cone from its blob area and centre.

    A sphere seen at angle theta off the optical axis with angular radius alpha projects to an
    ellipse with centre radius ``rho_c = f sin(theta)cos(theta) / (cos^2 theta - sin^2 alpha)``
    and area ``pi f^2 sin^2(alpha) cos(alpha) / (cos^2 theta - sin^2 alpha)^(3/2)``.

    Args:
        k: blob area / (pi f^2), dimensionless.
        g: blob-centre distance from the principal point / f, dimensionless.

    Returns:
        (s, q) with s = sin^2(alpha) and q = cos^2(theta).
    """
    # On-axis values start the fixed point; the two equations are only weakly coupled, so
    # alternating their exact one-variable inverses converges in a handful of iterations.
    s = k / (1.0 + k)
    q = 1.0 / (1.0 + g * g)
    g2 = g * g
    for _ in range(30):
        # Centre equation, solved for q given s (root of a quadratic; the larger root has q > s).
        b = 2.0 * g2 * s + 1.0
        disc = max(b * b - 4.0 * (g2 + 1.0) * g2 * s * s, 0.0)
        q = (b + math.sqrt(disc)) / (2.0 * (g2 + 1.0))
        # Area equation, s sqrt(1 - s) = k (q - s)^1.5: left rises, right falls in s -> bisection.
        lo, hi = 0.0, min(q, 2.0 / 3.0)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if mid * math.sqrt(1.0 - mid) < k * (q - mid) ** 1.5:
                lo = mid
            else:
                hi = mid
        s_new = 0.5 * (lo + hi)
        if abs(s_new - s) < 1e-13:
            s = s_new
            break
        s = s_new
    return s, q


def _overlap(a: Detection, b: Detection) -> bool:
    """Whether two blobs' discs overlap (centroids nearer than the sum of their radii)."""
    du = a.centroid_px[0] - b.centroid_px[0]
    dv = a.centroid_px[1] - b.centroid_px[1]
    return math.hypot(du, dv) < a.radius_px + b.radius_px


def _kept_below(det: Detection, mask: np.ndarray, below: np.ndarray) -> bool:
    """Whether at least half the target-colour pixels of `mask` in the square of side twice
    the blob's radius about its centroid are of the target's colour in `below` too (the
    square, not the centroid alone: a blob bitten by a highlight at its rim is a crescent whose
    centroid lies outside it)."""
    u, v = det.centroid_px
    r = max(det.radius_px, 1.0)
    h, w = mask.shape
    x0, x1 = max(0, int(u - r)), min(w, int(math.ceil(u + r)))
    y0, y1 = max(0, int(v - r)), min(h, int(math.ceil(v + r)))
    here = cv2.countNonZero(mask[y0:y1, x0:x1])
    both = cv2.bitwise_and(mask[y0:y1, x0:x1], below[y0:y1, x0:x1])
    return here > 0 and 2 * cv2.countNonZero(both) >= here


class TargetDetector:
    """Colour-blob detector that turns one RGB frame into a body-frame target position.

    Pipeline: RGB -> HSV threshold (``ColourConfig``) -> optional 3x3 closing -> largest
    8-connected blob (``cv2.connectedComponentsWithStats``) -> holes filled (a specular highlight
    is desaturated and would otherwise punch a hole) -> range and bearing.

    Range model. The blob's apparent radius is ``r_px = sqrt(area / pi)``. A sphere of radius R
    at centre distance D subtends the half-angle ``alpha = asin(R / D)``; on the optical axis its
    image is a disc of radius ``f tan(alpha)``, so ``D = R / sin(atan(r_px / f))``, and the
    position is D times the unit ray through the centroid. Off the axis the image is an ellipse,
    stretched radially by about 1 / cos(theta) and shifted outward; the formula above would then
    make the range about 9 % short at 20 deg off the axis and over 30 % short in the corners of a
    60 deg camera. The detector therefore solves the
    exact cone-section relations (``_solve_cone``) for alpha and the centre direction theta from
    the blob's area and centroid; on the axis this reduces to the formula above.

    Partly visible target. A blob touching the image border has lost area, so its area-based
    range is only an upper bound. The detector then fits the sphere's image cone to the visible
    part of the outline (``_fit_outline``: a linear least-squares fit of ``ray . n = 1``, exact
    for any visible arc, off-axis included) and keeps the fit when it is nearer than the
    area-based bound; otherwise (too few outline samples, degenerate fit) it keeps the bound.
    A 4-px sliver at the border stays unreliable either way; ``Detection.touches_border`` flags it.

    ``size_calibration`` multiplies the radius estimate: a lit sphere's shaded side falls below
    the value threshold, so the blob is smaller than the silhouette (ranges 11-13 % long with a
    plain non-emissive material, see NOTES-mujoco.md). A calibration against a real camera or the
    renderer sets it; 1.0 means none.
    """

    def __init__(
        self,
        fovy_deg: float,
        width: int,
        height: int,
        target_radius_m: float,
        size_calibration: float = 1.0,
        restoration: WaterRestoration | None = None,
        **colour_config: object,
    ) -> None:
        """Args:
        fovy_deg: vertical field of view of the camera, degrees, in (0, 180).
        width: image width, pixels.
        height: image height, pixels.
        target_radius_m: radius of the spherical target, metres.
        size_calibration: multiplicative factor on the apparent radius, dimensionless.
        restoration: the water's colour cast undone before the segmentation, at a ladder of
            ranges (``odin_mj.perception.restore``); None: the frame as it is.
        **colour_config: fields of ``ColourConfig`` (thresholds), e.g. ``min_area_px=10``.
        """
        if not 0.0 < fovy_deg < 180.0:
            raise ValueError(f"fovy_deg must be in (0, 180), got {fovy_deg}")
        if width < 1 or height < 1:
            raise ValueError(f"image size must be positive, got {width}x{height}")
        if target_radius_m <= 0.0:
            raise ValueError(f"target_radius_m must be positive, got {target_radius_m}")
        if size_calibration <= 0.0:
            raise ValueError(f"size_calibration must be positive, got {size_calibration}")
        self.fovy_deg = float(fovy_deg)
        self.width = int(width)
        self.height = int(height)
        self.target_radius_m = float(target_radius_m)
        self.size_calibration = float(size_calibration)
        if restoration is not None and not isinstance(restoration, WaterRestoration):
            raise TypeError(f"restoration must be a WaterRestoration, got {restoration!r}")
        self.restoration = restoration
        self.colour = ColourConfig(**colour_config)  # type: ignore[arg-type]
        self.focal_px = (self.height / 2.0) / math.tan(math.radians(self.fovy_deg) / 2.0)
        self.principal_px = (self.width / 2.0, self.height / 2.0)
        k = self.colour.close_kernel_px
        self._kernel = np.ones((k, k), np.uint8) if k > 1 else None

    # -- public ------------------------------------------------------------------------------

    def mask(self, rgb: np.ndarray) -> np.ndarray:
        """Binary target-colour mask (HxW uint8, 255 = target colour) after the closing."""
        self._check_frame(rgb)
        return self._mask(rgb)

    def _mask(self, rgb: np.ndarray, min_saturation: int | None = None) -> np.ndarray:
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
        c = self.colour
        saturation = c.min_saturation if min_saturation is None else min_saturation
        mask = None  # the union of the hue intervals' masks
        for low, high in c.hue_ranges:
            part = cv2.inRange(hsv, (low, saturation, c.min_value), (high, 255, 255))
            mask = part if mask is None else cv2.bitwise_or(mask, part)
        if self._kernel is not None:
            mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, self._kernel)
        return mask

    def detect(self, rgb: np.ndarray) -> Detection | None:
        """Detect the target in one frame.

        Args:
            rgb: (height, width, 3) uint8 RGB image, row 0 at the top.

        Returns:
            The largest target-coloured blob as a ``Detection`` (body frame, metres), or None
            when no blob reaches ``min_area_px``: the first of ``candidates``.
        """
        return next(self.candidates(rgb), None)

    def candidates(self, rgb: np.ndarray) -> Iterator[Detection]:
        """Every blob reaching ``min_area_px`` as a ``Detection``, the largest first (ties in
        labelling order: ``detect``'s pick first), each built when drawn (lazily: a bad frame
        raises at the first draw); ``odin_mj.perception.gating`` chooses among them. With a
        ``restoration``, the blobs of the frame restored at each rung whose own range falls in
        that rung's band (``odin_mj.perception.restore``), one per place (the largest kept
        where two overlap), the largest first."""
        if self.restoration is None:
            yield from self._blobs(self.mask(rgb))
            return
        self._check_frame(rgb)
        found: list[Detection] = []
        rest = self.restoration
        saturation = max(rest.min_saturation, self.colour.min_saturation)
        below = None  # the mask of the rung below
        for rung in range(len(rest.ranges_m)):
            mask = self._mask(rest.restored(rgb, rung), saturation)
            for det in self._blobs(mask):
                # The near face of the sphere, where its pixels' rays end, picks the rung; and
                # restored a rung short the target is still mostly its colour, which a surface
                # nearer than the rung, turned red only by over-correction, is not.
                if rest.rung_of(det.range_m - self.target_radius_m) != rung:
                    continue
                if below is None or _kept_below(det, mask, below):
                    found.append(det)
            below = mask
        found.sort(key=lambda d: -d.pixel_area)  # stable: rung order among equals
        kept: list[Detection] = []
        for det in found:
            if not any(_overlap(det, other) for other in kept):
                kept.append(det)
        yield from kept

    def _blobs(self, mask: np.ndarray) -> Iterator[Detection]:
        """The blobs of a target-colour mask (``candidates``), the largest first."""
        # The blobs are labelled inside the box holding every target-coloured pixel, its
        # corner moved to even coordinates: the labelling scans the image in 2 x 2 blocks, so
        # on the same block grid it finds the same blobs in the same order (which breaks ties
        # of area) as on the whole frame, at the cost of the box instead of the frame.
        bx, by, bw, bh = cv2.boundingRect(mask)
        if bw == 0:
            return
        ox, oy = bx - bx % 2, by - by % 2
        box = mask[oy : by + bh, ox : bx + bw]
        _, labels, stats, _ = cv2.connectedComponentsWithStats(box, connectivity=8)
        for best in (np.argsort(-stats[1:, cv2.CC_STAT_AREA], kind="stable") + 1).tolist():
            if stats[best, cv2.CC_STAT_AREA] < self.colour.min_area_px:
                return
            bx0, by0, w, h = (int(stats[best, i]) for i in range(4))
            blob = (labels[by0 : by0 + h, bx0 : bx0 + w] == best).astype(np.uint8)
            x0, y0 = ox + bx0, oy + by0  # in the frame
            contours, _ = cv2.findContours(blob, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            contour = max(contours, key=len)
            filled = np.zeros_like(blob)
            cv2.drawContours(filled, [contour], -1, 1, thickness=cv2.FILLED)
            filled |= blob  # drawContours can miss 1-px-wide spurs of the blob itself
            m = cv2.moments(filled, binaryImage=True)
            area = float(m["m00"])
            centroid = (x0 + m["m10"] / area + 0.5, y0 + m["m01"] / area + 0.5)

            touches = x0 == 0 or y0 == 0 or x0 + w == self.width or y0 + h == self.height
            radius = math.sqrt(area / math.pi) * self.size_calibration
            position = self.position_from_blob(centroid, radius)
            if touches:
                # The area only bounds the size from below here: fit the visible outline
                # instead.
                full = np.zeros((self.height, self.width), bool)
                full[y0 : y0 + h, x0 : x0 + w] = filled.astype(bool)
                fitted = self._fit_outline(full)
                if fitted is not None and fitted[1] < np.linalg.norm(position):
                    direction, distance = fitted
                    position = distance * direction
                    alpha = math.asin(self.target_radius_m / distance)
                    radius = self.focal_px * math.tan(alpha)

            yield Detection(
                position_body=_frozen(position),
                pixel_area=area,
                centroid_px=(float(centroid[0]), float(centroid[1])),
                radius_px=float(radius),
                touches_border=bool(touches),
            )

    def _fit_outline(self, blob: np.ndarray) -> tuple[np.ndarray, float] | None:
        """Fit the sphere's image cone to the outline of a full-image blob mask (HxW bool).

        A sphere's silhouette is the set of rays r at angle alpha from its centre direction c:
        ``r . c = cos(alpha)``, i.e. ``r . n = 1`` with ``n = c / cos(alpha)``, which is linear
        in n, so a least-squares solve over any visible arc of the outline gives c and alpha
        exactly, off-axis included. Outline samples are the midpoints between each blob pixel
        and an outside 4-neighbour ("cracks"): unbiased, unlike contour pixel centres, which sit
        half a pixel inside. Cracks only exist between two pixels inside the image, so the
        straight cut along the image border is excluded by construction.

        Returns:
            (unit direction (3,) body frame, distance in metres), or None when too few outline
            samples or a degenerate fit.
        """
        h_rows, h_cols = np.nonzero(blob[:, :-1] != blob[:, 1:])  # crack right of (row, col)
        v_rows, v_cols = np.nonzero(blob[:-1, :] != blob[1:, :])  # crack below (row, col)
        u = np.concatenate([h_cols + 1.0, v_cols + 0.5])
        v = np.concatenate([h_rows + 0.5, v_rows + 1.0])
        if u.size < 8:
            return None
        cx, cy = self.principal_px
        rays = np.stack([np.full_like(u, self.focal_px), -(u - cx), -(v - cy)], axis=1)
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        n, *_ = np.linalg.lstsq(rays, np.ones(len(rays)), rcond=None)
        norm = float(np.linalg.norm(n))
        if not np.isfinite(norm) or norm <= 1.0 or n[0] <= 0.0:
            return None
        cos_a = 1.0 / norm
        tan_a = math.sqrt(1.0 - cos_a * cos_a) / cos_a * self.size_calibration
        sin_a = tan_a / math.sqrt(1.0 + tan_a * tan_a)
        return n / norm, self.target_radius_m / sin_a

    def ray_body(self, u: float, v: float) -> np.ndarray:
        """Unit ray (3,) in the body frame through image point (u, v) in pixels."""
        cx, cy = self.principal_px
        ray = np.array([self.focal_px, -(u - cx), -(v - cy)])
        return ray / np.linalg.norm(ray)

    def position_from_blob(self, centre_px: tuple[float, float], radius_px: float) -> np.ndarray:
        """Body-frame target centre (3,), metres, from a blob's centre and equivalent radius.

        Args:
            centre_px: (u, v) blob centre, pixels (module convention).
            radius_px: radius of the disc with the blob's area, pixels (calibration applied).
        """
        f = self.focal_px
        du = centre_px[0] - self.principal_px[0]
        dv = centre_px[1] - self.principal_px[1]
        rho = math.hypot(du, dv)
        s, q = _solve_cone((radius_px / f) ** 2, rho / f)
        distance = self.target_radius_m / math.sqrt(max(s, 1e-18))
        cos_t = math.sqrt(q)
        sin_t = math.sqrt(max(1.0 - q, 0.0))
        if rho > 0.0:
            right, down = sin_t * du / rho, sin_t * dv / rho
        else:
            right = down = 0.0
        # Camera (optical, right, down) -> body (x forward, y left, z up).
        return distance * np.array([cos_t, -right, -down])

    def project(self, position_body: np.ndarray) -> tuple[float, float]:
        """Image point (u, v), pixels, of a body-frame point; inverse of ``ray_body``."""
        x, y, z = (float(c) for c in position_body)
        if x <= 0.0:
            raise ValueError(f"point {position_body} is behind the camera")
        f = self.focal_px
        return self.principal_px[0] - f * y / x, self.principal_px[1] - f * z / x

    # -- helpers -----------------------------------------------------------------------------

    def _check_frame(self, rgb: np.ndarray) -> None:
        if not isinstance(rgb, np.ndarray):
            raise ValueError(f"frame must be a numpy array, got {type(rgb).__name__}")
        if rgb.dtype != np.uint8:
            raise ValueError(f"frame must be uint8, got dtype {rgb.dtype}")
        expected = (self.height, self.width, 3)
        if rgb.shape != expected:
            raise ValueError(f"frame must have shape {expected} (H, W, RGB), got {rgb.shape}")


# --------------------------------------------------------------------------------------------
# Behavior input
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class TargetState:
    """Input of the target-following behavior (Table II), body frame.

    Attributes:
        error: (3,) target position minus ``DESIRED_TARGET_POSITION_BODY``, metres, clipped to
            [-3, 3] (x_t, y_t, z_t of Table II).
        velocity: (3,) target velocity estimate, m/s, clipped to [-0.3, 0.3] (v_xt, v_yt, v_zt).
        visible: whether the target was detected this period.
        activation: 1.0 when visible, else 0.0 (Table II).
    """

    error: np.ndarray = field(default_factory=lambda: _frozen(np.zeros(3)))
    velocity: np.ndarray = field(default_factory=lambda: _frozen(np.zeros(3)))
    visible: bool = False
    activation: float = 0.0


def target_state(position_body: np.ndarray | None, velocity_body: np.ndarray) -> TargetState:
    """Codify a detection for the target-following behavior (Table II).

    Args:
        position_body: detected target position (3,), body frame, metres; None if not visible.
        velocity_body: target velocity estimate (3,), body frame, m/s.

    Returns:
        The clipped state. When the target is not visible the behavior is inactive
        (activation 0), so its inputs do not matter; error and velocity are then zeros rather
        than stale values, which keeps the state a pure function of this period's inputs.
    """
    velocity = np.asarray(velocity_body, dtype=float)
    if velocity.shape != (3,):
        raise ValueError(f"velocity_body must have shape (3,), got {velocity.shape}")
    if position_body is None:
        return TargetState()
    position = np.asarray(position_body, dtype=float)
    if position.shape != (3,):
        raise ValueError(f"position_body must have shape (3,), got {position.shape}")
    error = np.clip(
        position - DESIRED_TARGET_POSITION_BODY, -TARGET_ERROR_LIMIT_M, TARGET_ERROR_LIMIT_M
    )
    vel = np.clip(velocity, -TARGET_VELOCITY_LIMIT_MPS, TARGET_VELOCITY_LIMIT_MPS)
    return TargetState(error=_frozen(error), velocity=_frozen(vel), visible=True, activation=1.0)
