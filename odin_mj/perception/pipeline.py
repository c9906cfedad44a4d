"""One behavior period's perception: the onboard camera and the sonar ring, read once.

`Perception.sense(dt)` renders `front_camera` off-screen, runs the colour-segmentation
`TargetDetector`, feeds the detection, placed with the vehicle's navigated pose, to the
alpha-beta filter (the target's velocity through the water, in the body frame) and reduces
the eight sonar returns to the obstacle centre (Table I). With `ground_truth=True` the target's
position comes from the simulator instead of the camera (same filter, same codification), so
the cost of perception in learning and tracking can be measured.

`sense_all(perceptions, dts)` senses many vehicles at once (a lockstep's): each vehicle's own
work in turn (its sensor pass, frame, detection, filter and random draws, from its own
generator), then Table I's codification of every scan in one vectorised pass per beam geometry
(`SonarGeometry.obstacle_states`). `Perception.sense` is `sense_all` of one, so a vehicle's
percept has the same bits sensed alone or with others.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from odin_mj.perception.camera import (
    Detection,
    TargetDetector,
    TargetState,
    target_state,
)
from odin_mj.perception.gating import DEFAULT_GATE, TrackFrame
from odin_mj.perception.restore import WaterRestoration
from odin_mj.perception.sonar import DIAGONAL_RULES, ObstacleState, SonarGeometry, SonarNoise
from odin_mj.perception.tracker import AlphaBetaFilter, TrackerConfig
from odin_mj.perception.water import WATER_LEVELS, WaterLevel, water_attenuation, water_level
from odin_mj.sim import names
from odin_mj.sim.params import BEHAVIOR_PERIOD_S
from odin_mj.sim.physics import OdinPhysics
from odin_mj.sim.pool import WATER_SURFACE_Z
from odin_mj.sim.render import onboard_camera

#: Choices of ``PerceptionConfig.velocity_input``.
VELOCITY_INPUTS = ("water", "relative")


@dataclass(frozen=True)
class PerceptionConfig:
    """Perception settings; the defaults are the mission's."""

    camera_width: int = 160  #: px; 160 x 120 renders in ~2.5 ms on the CPU
    camera_height: int = 120  #: px
    ground_truth: bool = False  #: target position from the simulator, not the camera
    sonar_noise_m: float = 0.0  #: sonar range noise (1 sigma, m); off by default
    sonar_dropout: float = 0.0  #: probability that a sonar reads no return; off by default
    #: Echoes nearer than this (m) are not received (the transducer still rings from its own
    #: ping: the blanking distance); 0 = off.
    sonar_min_range_m: float = 0.0
    #: A smooth face (tile walls, floor, surface) reflects a beam arriving more than this many
    #: degrees off its normal mostly away (specular): such an echo is lost with probability
    #: ``sonar_steep_dropout``. 90 = off.
    sonar_incidence_max_deg: float = 90.0
    sonar_steep_dropout: float = 0.0  #: probability of losing a steep echo off a smooth face
    #: The realistic profile's image filter: water attenuation at one distance, the target's,
    #: for the whole image (0 = off). ``water`` models the same per pixel and supersedes it; it
    #: stays for the realistic profile's committed results, and the two do not combine.
    camera_turbidity: float = 0.0
    camera_noise_sigma: float = 0.0  #: additive image noise, 8-bit levels (1 sigma); off
    size_calibration: float = 1.0  #: detector's apparent-radius scale factor
    #: Table II's "target velocity estim.": "water", the target's velocity through the water
    #: (default, see ``Perception.sense``), or "relative", the rate of change of the body-frame
    #: detection (the target's velocity relative to the vehicle, as the camera sees it).
    velocity_input: str = "water"
    #: The target tracker's gains (Table II's speed estimate).
    tracker: TrackerConfig = dataclasses.field(default_factory=TrackerConfig)
    #: The up-looking sonar echoes from the water surface (models/README.md step 14). With
    #: this on, an echo whose point lies within ``surface_echo_tolerance_m`` of the surface, as
    #: ODIN's pressure sensor places it (its depth), is recognised as the surface and left out
    #: of Table I's obstacle codification: the surface bounds the pool but is not an obstacle
    #: the mission avoids (the paper's behaviors avoid "objects, walls, etc."). Off: the
    #: surface is an obstacle like a wall (measured in docs/physics.md).
    surface_echo_filter: bool = True
    surface_echo_tolerance_m: float = 0.25  #: m: beam spread, tilt and range noise
    #: The water and light the camera sees through, a level of ``water.WATER_LEVELS`` (fog,
    #: per-pixel absorption, light; docs/water.md); "clear" is the paper's ideal pool.
    water: str = "clear"
    #: Gate the detector's blobs by the track's prediction (position, size, speed) and remember
    #: the blobs passed over (``odin_mj.perception.gating.DEFAULT_GATE``), for a scene with
    #: something else of the target's colour in it (docs/lookalike.md). Off: the paper's
    #: detector, the largest blob is the target. Off by default because it is not neutral in
    #: the paper's pool: where the camera sits inside the target sphere (a training reset puts
    #: the target on the vehicle) its outline falls into fragments, which the gate rejects
    #: and the detector took (10 of Fig. 11's 13 trials change, measured).
    target_gate: bool = False
    #: Undo the water's colour cast before the colour segmentation, at a ladder of ranges
    #: checked against each blob's size (``odin_mj.perception.restore``; the water's
    #: coefficients taken as calibrated, docs/water.md). Nothing to undo in "clear" water:
    #: there it changes nothing. Off: the paper's detector on the frame as it is.
    water_restoration: bool = False
    #: Table I's codification of the 45-degree sonar beams (``sonar.DIAGONAL_RULES``):
    #: "activation", as built, they feed the activation and no axis of the centre; "unexplained",
    #: a return the neighbouring axis beam does not explain as one wall enters both axes it
    #: looks along (docs/obstacles.md). The shipped weights were learnt with "activation".
    sonar_diagonals: str = "activation"

    def __post_init__(self) -> None:
        water_level(self.water)  # ValueError naming the levels
        if self.sonar_diagonals not in DIAGONAL_RULES:
            raise ValueError(
                f"sonar_diagonals must be one of {DIAGONAL_RULES}, got {self.sonar_diagonals!r}"
            )
        for name in ("target_gate", "water_restoration"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"{name} must be a bool, got {getattr(self, name)!r}")
        if self.water != "clear" and self.camera_turbidity > 0:
            raise ValueError(
                f"water {self.water!r} and camera_turbidity {self.camera_turbidity} both model "
                "the water: choose one (a water level replaces the realistic profile's turbidity)"
            )
        if self.velocity_input not in VELOCITY_INPUTS:
            raise ValueError(
                f"velocity_input must be one of {VELOCITY_INPUTS}, got {self.velocity_input!r}"
            )
        for name in ("sonar_dropout", "sonar_steep_dropout"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        for name in (
            "sonar_noise_m",
            "sonar_min_range_m",
            "camera_turbidity",
            "camera_noise_sigma",
        ):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not 0.0 < self.sonar_incidence_max_deg <= 90.0:
            raise ValueError(
                f"sonar_incidence_max_deg must be in (0, 90], got {self.sonar_incidence_max_deg}"
            )

    @classmethod
    def realistic(cls, **overrides) -> PerceptionConfig:
        """Sensors as a pool has them (every value an assumption, docs/physics.md):

        - sonar range noise 3 cm (1 sigma): about 1 % of a 3 m range, a small pool sonar's
          resolution;
        - 2 % of pings lost at random (interference, a missed threshold);
        - no echo nearer than 0.3 m (blanking while the transducer rings after its ping);
        - echoes off the smooth tiles, floor or surface arriving more than 40 deg off the face's
          normal lost 90 % of the time (specular reflection: a 12 deg beam gets little back
          from a smooth face beyond about half its width plus the tiles' roughness);
        - turbidity 0.5 (half the attenuation of `water.WATER_ATTENUATION_PER_M`: a pool
          with some suspended matter) and image noise of 3 levels in 255 (1 sigma).

        The defaults (`PerceptionConfig()`) stay the paper's ideal pool. A ``water`` level
        other than "clear" among `overrides` replaces the turbidity (`in_water`).
        """
        values = dict(
            sonar_noise_m=0.03,
            sonar_dropout=0.02,
            sonar_min_range_m=0.3,
            sonar_incidence_max_deg=40.0,
            sonar_steep_dropout=0.9,
            camera_turbidity=0.5,
            camera_noise_sigma=3.0,
        )
        if overrides.get("water", "clear") != "clear":
            values["camera_turbidity"] = 0.0
        values.update(overrides)
        return cls(**values)

    def in_water(self, water: str) -> PerceptionConfig:
        """This configuration in water level `water`; a level other than "clear" replaces the
        realistic profile's one-distance turbidity (``camera_turbidity``)."""
        turbidity = self.camera_turbidity if water == "clear" else 0.0
        return dataclasses.replace(self, water=water, camera_turbidity=turbidity)

    @property
    def water_level(self) -> WaterLevel:
        """The ``WaterLevel`` of ``water``."""
        return WATER_LEVELS[self.water]

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True, eq=False)
class Percept:
    """What the behaviors see in one period (all body frame, SI)."""

    target: TargetState
    obstacle: ObstacleState
    detection: Detection | None
    sonar_ranges: np.ndarray
    frame: np.ndarray | None  #: the camera image, when rendered
    #: The vehicle's own velocity (u, v, w), m/s, body frame, as the navigation measures it
    #: (what the low-level controller reads): the optional third target-following input, see
    #: ``TargetFollowingBehavior`` (not one of Table II's inputs).
    own_velocity: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))


class Perception:
    """The camera + detector + filter and the sonar reduction of one vehicle."""

    def __init__(
        self,
        physics: OdinPhysics,
        config: PerceptionConfig = PerceptionConfig(),
        seed: int = 0,
    ) -> None:
        self.physics = physics
        self.config = config
        model = physics.model.ptr
        cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, names.FRONT_CAMERA)
        target_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, names.TARGET_GEOM)
        #: Optical centre in the body frame: the detector measures from there.
        self.camera_offset_body = model.cam_pos[cam].copy()
        self.detector = TargetDetector(
            fovy_deg=float(model.cam_fovy[cam]),
            width=config.camera_width,
            height=config.camera_height,
            target_radius_m=float(model.geom_size[target_geom, 0]),
            size_calibration=config.size_calibration,
            restoration=(
                WaterRestoration(config.water_level)
                if config.water_restoration and not config.water_level.is_clear
                else None
            ),
        )
        self.filter = AlphaBetaFilter(
            config.tracker.alpha,
            config.tracker.beta,
            max_misses=config.tracker.max_misses,
            gate=DEFAULT_GATE if config.target_gate else None,
        )
        self.origins_body, self.directions_body = physics.sonar_geometry_body()
        #: The sonar ring's geometry, checked once: Table I's codification of every scan.
        self.sonar_geometry = SonarGeometry(self.origins_body, self.directions_body)
        rng = np.random.default_rng(seed)
        self.sonar_noise = (
            SonarNoise(config.sonar_noise_m, config.sonar_dropout, rng)
            if config.sonar_noise_m > 0 or config.sonar_dropout > 0
            else None
        )
        self._rng = rng
        self._camera = None
        if not config.ground_truth:
            self._camera = onboard_camera(physics, config.camera_width, config.camera_height)
        #: Set True to drop the target from the camera (fault injection: target lost).
        self.target_hidden = False

    @property
    def camera(self):  # noqa: ANN201 (odin_mj.sim.render.CameraRenderer)
        """The onboard camera's renderer, or None for a ground-truth perception."""
        return self._camera

    def reset(self) -> None:
        self.filter.reset()
        self.target_hidden = False

    def render(self) -> np.ndarray:
        """The onboard camera's image now (H x W x 3 uint8), with the optional turbidity.

        A water level other than "clear" draws with its fog and light (the camera's look, set
        at the first frame) and reads each pixel's distance with the frame (~0.3 ms more at
        160 x 120, docs/water.md) for its absorption; "clear" renders as before, bit for bit.
        """
        if self._camera is None:
            raise RuntimeError("ground-truth perception renders no camera")
        c = self.config
        level = c.water_level
        if not level.is_clear:
            look = level.scene_look()
            if self._camera.look != look:
                self._camera.set_look(look)
            frame, depth = self._camera.render_with_depth()
            # The water ends at its surface: the surface plane is drawn transparent, without
            # depth, so a pixel looking up through it reads the skybox beyond (docs/water.md).
            depth = np.minimum(depth, self._camera.plane_depth(WATER_SURFACE_Z))
            distance = depth * self._camera.ray_per_depth
            return level.apply(frame, distance, depth, self._rng, c.camera_noise_sigma)
        frame = self._camera.render()
        if c.camera_turbidity > 0 or c.camera_noise_sigma > 0:
            rel = self.physics.target_position_body()
            frame = water_attenuation(
                frame,
                float(np.linalg.norm(rel)),
                c.camera_turbidity,
                self._rng,
                noise_sigma=c.camera_noise_sigma,
            )
        return frame

    def detect(self, dt: float | None = None) -> tuple[Detection | None, np.ndarray | None]:
        """Target detection (body frame, from the hull centre) and the frame it came from.

        ``dt``: seconds since the tracker's last update (``_read`` passes the period). With it,
        a track and the filter's gate, the track picks the target among the detector's blobs
        (``odin_mj.perception.gating.choose``: a look-alike of the target's colour is passed
        over, a blob outside the gate is a miss); without, the largest blob is the target, as
        the detector has it.
        """
        if self.target_hidden:
            return None, None
        if self._camera is None:
            rel = self.physics.target_position_body()
            # Ground truth still needs the target's centre in the camera's field of view.
            in_camera = rel - self.camera_offset_body
            if in_camera[0] <= 0:
                return None, None
            u, v = self.detector.project(in_camera)
            if not (0 <= u < self.config.camera_width and 0 <= v < self.config.camera_height):
                return None, None
            return Detection(rel, float("nan"), (u, v)), None
        frame = self.render()
        gate = self.filter.gate
        if gate is None or dt is None:
            det = self.detector.detect(frame)
        else:
            relative = self.config.velocity_input == "relative"
            where = TrackFrame(
                np.zeros(3) if relative else self.physics.position_world(),
                np.eye(3) if relative else self.physics.rotation_world(),
                self.camera_offset_body,
            )
            det = gate.choose(
                self.detector.candidates(frame),
                where,
                self.filter.predict(dt),
                self.filter.last_measurement,
                self.filter.since_measurement(dt),
                float(self.physics.data.time),
                self.detector.focal_px,
                self.detector.target_radius_m,
            )
        if det is not None:
            det = Detection(
                det.position_body + self.camera_offset_body,
                det.pixel_area,
                det.centroid_px,
                det.radius_px,
                det.touches_border,
            )
        return det, frame

    def sense(self, dt: float = BEHAVIOR_PERIOD_S) -> Percept:
        """Read the camera and the sonars once (one behavior period of `dt` seconds):
        `sense_all` of this perception alone."""
        return sense_all((self,), (dt,))[0]

    def _read(self, dt: float) -> _Reading:
        """This vehicle's part of a period's sensing: everything but Table I's codification."""
        # One forward pass: the camera renders the current kinematics (a moved mocap target
        # included) and the sonar rays are cast at the current pose.
        self.physics.refresh_sensors()
        det, frame = self.detect(dt)
        rotation = self.physics.rotation_world()  # the pose is fixed until the next step
        # Table II's input is "an estimation of the target speed". The filter runs on the
        # target's position in the navigation frame (camera detection placed with the
        # vehicle's navigated pose), so it estimates the target's velocity through the water:
        # the feed-forward a follower needs. A velocity relative to the vehicle makes a target
        # moving steadily look like one standing still, and adding the vehicle's instantaneous
        # velocity to a filtered relative one feeds the vehicle's own velocity back into the
        # command (measured: the loop oscillates).
        if self.config.velocity_input == "relative":
            velocity = self.filter.update(None if det is None else det.position_body, dt)
        else:
            fixed = None
            if det is not None:
                fixed = self.physics.position_world() + rotation @ det.position_body
            velocity = rotation.T @ self.filter.update(fixed, dt)
        target = target_state(None if det is None else det.position_body, velocity)
        ranges = self.physics.sonar_ranges()
        ranges = self._sonar_effects(ranges, rotation)
        if self.sonar_noise is not None:
            ranges = self.sonar_noise.apply(ranges)
        obstacles = ranges
        if self.config.surface_echo_filter:
            obstacles = self.without_surface_echo(ranges, rotation)
        own = rotation.T @ self.physics.data.qvel[0:3]  # physics.velocity_body()
        return _Reading(target, det, ranges, obstacles, frame, own)

    def _sonar_effects(self, ranges: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """Blanking distance and steep echoes off smooth faces (both off by default)."""
        c = self.config
        ranges = np.asarray(ranges, dtype=float)
        if c.sonar_min_range_m > 0:
            ranges = np.where(ranges < c.sonar_min_range_m, np.inf, ranges)
        if c.sonar_incidence_max_deg < 90.0 and c.sonar_steep_dropout > 0:
            steep = self.steep_echoes(ranges, c.sonar_incidence_max_deg, rotation=rotation)
            # One draw per beam every period, whatever the ranges, for a reproducible sequence.
            lost = steep & (self._rng.random(len(ranges)) < c.sonar_steep_dropout)
            ranges = np.where(lost, np.inf, ranges)
        return ranges

    def steep_echoes(
        self,
        ranges: np.ndarray,
        max_deg: float,
        tol_m: float = 0.2,
        rotation: np.ndarray | None = None,
    ) -> np.ndarray:
        """Which echoes come off one of the pool's smooth faces more than `max_deg` off its
        normal: the echo point, along the beam axis, within `tol_m` of a face (ground-truth
        geometry; the sensor model, not what ODIN knows). `rotation`: the body-to-world
        rotation now, when the caller has it (else read from the physics)."""
        if rotation is None:
            rotation = self.physics.rotation_world()
        finite = np.isfinite(ranges)
        r = np.where(finite, ranges, 0.0)
        dirs = self.directions_body @ rotation.T
        points = (
            self.physics.position_world()
            + (self.origins_body + r[:, None] * self.directions_body) @ rotation.T
        )
        face_points, normals = self.physics.pool_faces_world()
        gap = np.abs(np.einsum("bkj,kj->bk", points[:, None, :] - face_points[None], normals))
        face = gap.argmin(axis=1)
        on_face = gap[np.arange(len(r)), face] <= tol_m
        cos_incidence = -np.einsum("bj,bj->b", dirs, normals[face])
        steep = cos_incidence < np.cos(np.radians(max_deg))
        return finite & on_face & steep

    def without_surface_echo(
        self, ranges: np.ndarray, rotation: np.ndarray | None = None
    ) -> np.ndarray:
        """`ranges` with the surface's echoes read as no return (np.inf).

        Each echo's point along its beam axis is placed in height with the navigated attitude
        and the depth (pressure sensor: the hull centre's depth); an echo within the tolerance
        of the water surface is the surface's. `rotation`: the body-to-world rotation now,
        when the caller has it (else read from the physics).
        """
        if rotation is None:
            rotation = self.physics.rotation_world()
        points = self.origins_body + np.where(np.isfinite(ranges), ranges, 0.0)[:, None] * (
            self.directions_body
        )
        height = -self.physics.depth() + points @ rotation[2]  # world z of each echo point
        surface = np.isfinite(ranges) & (
            np.abs(height - WATER_SURFACE_Z) <= self.config.surface_echo_tolerance_m
        )
        return np.where(surface, np.inf, ranges)

    def close(self) -> None:
        """Release the onboard camera's renderer."""
        if self._camera is not None:
            self._camera.close()


@dataclass(frozen=True, eq=False)
class _Reading:
    """One vehicle's period before Table I's codification (``Perception._read``)."""

    target: TargetState
    detection: Detection | None
    ranges: np.ndarray  #: what the sonars read (effects and noise applied)
    obstacle_ranges: np.ndarray  #: those Table I codifies (the surface's echoes left out)
    frame: np.ndarray | None
    own_velocity: np.ndarray


def sense_all(perceptions: Sequence[Perception], dts: Sequence[float]) -> list[Percept]:
    """``[p.sense(dt) for p, dt in zip(perceptions, dts)]``, the sonar codification batched.

    Each vehicle's own work runs in turn, in list order: its sensor pass, frame and detection,
    tracker, sonar effects and noise, every random draw from its own generator in the order
    it makes them alone. Table I's codification (``SonarGeometry.obstacle_states``) then runs
    once for all the scans of one beam geometry, and gives each the bits it has alone.
    """
    if len(perceptions) != len(dts):
        raise ValueError(f"expected {len(perceptions)} periods, got {len(dts)}")
    readings = [p._read(float(dt)) for p, dt in zip(perceptions, dts, strict=True)]
    groups: dict[tuple, list[int]] = {}
    for i, perception in enumerate(perceptions):
        rule = perception.config.sonar_diagonals
        groups.setdefault((perception.sonar_geometry.key, rule), []).append(i)
    obstacles: list[ObstacleState | None] = [None] * len(perceptions)
    for members in groups.values():
        geometry = perceptions[members[0]].sonar_geometry
        scans = np.stack([readings[i].obstacle_ranges for i in members])
        rule = perceptions[members[0]].config.sonar_diagonals
        states = geometry.obstacle_states(scans, diagonals=rule)
        for i, state in zip(members, states, strict=True):
            obstacles[i] = state
    return [
        Percept(r.target, o, r.detection, r.ranges, r.frame, r.own_velocity)
        for r, o in zip(readings, obstacles, strict=True)
    ]
