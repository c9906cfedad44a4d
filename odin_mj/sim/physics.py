"""The physics layer: ODIN in its pool as a dm_control `Physics` with named accessors.

Frames: *world* is MuJoCo's z-up frame of models/pool.xml (water surface z = 0). *Body* is the
frame of body `odin`: origin at the hull centre, x forward along the camera, y left, z up.
SI units throughout. Element ids are resolved once from the names in `odin_mj.sim.names`; the
accessors then read MuJoCo's arrays directly (named indexing costs microseconds a call).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco

from odin_mj.sim import kernels, names, params
from odin_mj.sim.clearance import HullSurroundings
from odin_mj.sim.pool import WATER_SURFACE_Z

#: Sonar range limit (m): returns beyond it, and rays that hit nothing (MuJoCo's -1), read as
#: "no return", np.inf. Table I codifies obstacles within 4 m; 5 m leaves margin (assumption,
#: models/README.md step 6).
SONAR_ECHO_LIMIT_M = 5.0

_SENSOR_OFF = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)


def thruster_dead_band(
    command: np.ndarray, dead_band: float = params.THRUST_DEAD_BAND
) -> np.ndarray:
    """The thrust (N) the thrusters deliver for a command (N), before saturation and lag: none
    while |command| <= dead_band (the motor does not turn), command - sign(command) dead_band
    beyond (the thrust curve starts from zero at the dead band's edge). Any shape; signed
    zeros as `_dead_band` (the batch's kernel, `kernels.dead_band`, repeats it;
    tests/test_physics.py compares them with sign(c) max(|c| - d, 0))."""
    command = np.asarray(command, dtype=float)
    return kernels.dead_band(command.ravel(), float(dead_band)).reshape(command.shape)


def _dead_band(c: float, d: float) -> float:
    """`thruster_dead_band` of one command: sign(c) max(|c| - d, 0), operation for operation,
    signed zeros included (a zero command gives +0, a NaN stays NaN)."""
    if c > 0.0:
        return max(c - d, 0.0)
    if c < 0.0:
        return -max(-c - d, 0.0)
    return 0.0 if c == 0.0 else c


def submerged_fraction(centre_z: float, radius: float, surface_z: float = WATER_SURFACE_Z) -> float:
    """Fraction of a sphere's volume below the surface: a spherical cap of height h,
    V_cap = pi h^2 (3 R - h) / 3, with h = R - (centre_z - surface_z) clipped to [0, 2 R]."""
    height = centre_z - surface_z
    if height <= -radius:
        return 1.0  # exactly: the deep case must not look "at the surface" by a rounding
    if height >= radius:
        return 0.0
    h = radius - height
    return h * h * (3.0 * radius - h) / (4.0 * radius**3)


def rotation_matrices(quats: np.ndarray) -> np.ndarray:
    """Body-to-world rotation matrices (n, 3, 3) of unit quaternions (n, 4) (w, x, y, z): the
    vehicle axis of a batch of vehicles (`odin_mj.sim.batch`). Bit for bit `mju_quat2Mat`,
    whose products and sums `kernels.rotation_matrices` repeats in its order
    (tests/test_batch_vehicles.py compares them)."""
    return kernels.rotation_matrices(np.ascontiguousarray(quats, dtype=float))


def body_rates(qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """The six body rates (u, v, w, p, q, r; m/s and rad/s) of a batch of vehicles (n, 6) from
    their joint positions (n, 7) and velocities (n, 6): R^T times the slides' rates, then the
    ball joint's (already body frame). Bit for bit `OdinPhysics.velocity_body` and
    `angular_velocity_body` of each (`kernels.body_rates`)."""
    return kernels.body_rates(
        np.ascontiguousarray(qpos, dtype=float), np.ascontiguousarray(qvel, dtype=float)
    )


class PhysicsError(RuntimeError):
    """The simulation reached a non-finite state."""


def non_finite_state(time_s: float) -> PhysicsError:
    """The error of a step that left a non-finite state, naming the time after it (s)."""
    return PhysicsError(f"non-finite state at t = {time_s:.3f} s")


def check_model_path(path: str | os.PathLike) -> Path:
    """Return `path` as a Path, or raise FileNotFoundError naming it."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"MJCF model not found: {path}")
    return path


class OdinPhysics(dm_mujoco.Physics):
    """ODIN's physics, with accessors whose names carry their frame."""

    @classmethod
    def from_pool(cls, path: str | os.PathLike = names.POOL_XML) -> OdinPhysics:
        """Load the pool scene (default models/pool.xml) at the `neutral` keyframe."""
        physics = cls.from_xml_path(str(check_model_path(path)))
        physics.reset_to_neutral()
        return physics

    # dm_control calls this on construction and whenever the model is reloaded.
    def _reload_from_data(self, data) -> None:  # noqa: ANN001 (dm_control's signature)
        super()._reload_from_data(data)
        self._resolve_ids()

    def _resolve_ids(self) -> None:
        m = self.model.ptr
        obj = mujoco.mjtObj

        def sensor_slice(name: str) -> slice:
            i = mujoco.mj_name2id(m, obj.mjOBJ_SENSOR, name)
            if i < 0:
                raise KeyError(f"sensor {name!r} missing from the model")
            adr = m.sensor_adr[i]
            return slice(adr, adr + m.sensor_dim[i])

        # The raw MjModel and MjData, for the per-tick stepping (dm_control's `model.ptr` and
        # `data.ptr` are two property calls each); a reload passes here again.
        self._mj_model, self._mj_data = m, self.data.ptr
        self._vehicle_body = mujoco.mj_name2id(m, obj.mjOBJ_BODY, names.VEHICLE_BODY)
        self._hull_geom = mujoco.mj_name2id(m, obj.mjOBJ_GEOM, names.HULL_GEOM)
        self._pos = sensor_slice(names.POSITION_SENSOR)
        self._quat = sensor_slice(names.ORIENTATION_SENSOR)
        self._vel = sensor_slice(names.VELOCITY_SENSOR)
        self._gyro = sensor_slice(names.GYRO_SENSOR)
        sonar = [sensor_slice(s) for s in names.SONARS]
        self._sonar_rows = np.array([[*range(s.start, s.stop)] for s in sonar])
        self._actuators = np.array(
            [mujoco.mj_name2id(m, obj.mjOBJ_ACTUATOR, t) for t in names.THRUSTERS]
        )
        self._nominal_gain = m.actuator_gainprm[self._actuators, 0].copy()
        target = mujoco.mj_name2id(m, obj.mjOBJ_BODY, names.TARGET_BODY)
        self._target_mocap = int(m.body_mocapid[target]) if target >= 0 else -1
        pool = [mujoco.mj_name2id(m, obj.mjOBJ_GEOM, g) for g in names.POOL_GEOMS]
        self._pool_geoms = np.array([g for g in pool if g >= 0])
        self._surroundings = HullSurroundings(m, self._pool_geoms)
        self._sensor_stale = True
        self._transducer_sites = np.array(
            [mujoco.mj_name2id(m, obj.mjOBJ_SITE, s) for s in names.SONAR_TRANSDUCERS]
        )
        # The water surface (see `step_physics`): the buoyancy body's nominal upthrust and the
        # hull's nominal fluid-model scale, restored whenever the hull is fully submerged.
        self._buoyancy_body = mujoco.mj_name2id(m, obj.mjOBJ_BODY, names.BUOYANCY_BODY)
        self._hull_radius = float(m.geom_size[self._hull_geom, 0])
        self._nominal_buoyancy = float(
            m.body_gravcomp[self._buoyancy_body]
            * m.body_mass[self._buoyancy_body]
            * np.linalg.norm(m.opt.gravity)
        )
        self._nominal_fluid_scale = float(m.geom_fluid[self._hull_geom, 0])
        self._at_surface = False

    # ------------------------------------------------------------------ stepping
    def reset_to_neutral(self) -> None:
        """Reset to keyframe `neutral`: at rest at mid depth, heading world +y, thrusters off."""
        key = mujoco.mj_name2id(self.model.ptr, mujoco.mjtObj.mjOBJ_KEY, names.NEUTRAL_KEY)
        with self.reset_context():
            mujoco.mj_resetDataKeyframe(self.model.ptr, self.data.ptr, key)
        self._apply_surface()
        self._sensor_stale = True

    def submerged_fraction(self) -> float:
        """Fraction of the hull's volume below the water surface (1 at depth, 0 in the air)."""
        return submerged_fraction(float(self.data.qpos[2]), self._hull_radius)

    def _apply_surface(self) -> None:
        """Scale the buoyancy and the hull's fluid forces to the submerged fraction f.

        Plain MJCF cannot vary `gravcomp` with depth. The buoyancy body's gravcomp keeps pushing
        the full B up; this adds -(1 - f) B at the same point (its `xfrc_applied`), so the
        upthrust is f B. The cap's centre of buoyancy stays on the vertical through the hull
        centre, so applying it there keeps the righting moment exact. The drag of the hull's
        fluid model (and its cancelling Magnus/added-mass pair) is scaled by f too, through the
        geom's fluid interaction coefficient (an approximation: wetted area ~ volume). The
        added mass (armature) stays that of the submerged hull.
        """
        f = self.submerged_fraction()
        at_surface = f < 1.0
        if not at_surface and not self._at_surface:
            return  # deep: nothing to do, nominal values in place
        m, d = self._mj_model, self._mj_data
        d.xfrc_applied[self._buoyancy_body, :] = 0.0
        d.xfrc_applied[self._buoyancy_body, 2] = -(1.0 - f) * self._nominal_buoyancy
        # Above 0 even in the air: a zero coefficient would hand the body to MuJoCo's
        # inertia-box fluid model instead.
        m.geom_fluid[self._hull_geom, 0] = max(f, 1e-9) * self._nominal_fluid_scale
        self._at_surface = at_surface

    def _may_reach_surface(self, opt: mujoco.MjOption, d: mujoco.MjData, nstep: int) -> bool:
        """Whether the hull top could break the surface within `nstep` steps (with margin)."""
        top = float(d.qpos[2]) + self._hull_radius
        reach = abs(float(d.qvel[2])) * nstep * float(opt.timestep)
        return self._at_surface or top + reach + 0.05 > WATER_SURFACE_Z

    @property
    def at_surface(self) -> bool:
        """Whether the hull was at or above the surface after the last step (its buoyancy
        and drag scaled): the part of `_may_reach_surface` that is not in qpos and qvel."""
        return self._at_surface

    @property
    def hull_radius(self) -> float:
        """The hull sphere's radius (m), from the compiled model."""
        return self._hull_radius

    def step_physics(self, nstep: int = 1) -> None:
        """Advance `nstep` MuJoCo steps with the current controls (our fast stepping path).

        Sensors are not evaluated during these steps: the navigation state is read from
        qpos/qvel (exact), and the sonar rays (8x the cost of the rest of a step) are cast by
        `refresh_sensors` when they are read. Deep in the water: one `mj_step` call with
        `nstep`, one finiteness check (`odin-mj bench` compares this against bare
        `mujoco.mj_step` loops). Near the surface: one step at a time, each with the buoyancy
        and drag of the submerged part (`_apply_surface`); plain MuJoCo keeps the full
        buoyancy at any height.

        The one other `mj_step` call site of the package's loop is `VehicleBatch.advance`
        (`odin_mj.sim.batch`): for a vehicle that cannot reach the surface within the tick
        (this method's test, on the batch's gathered state) it makes this method's deep call
        itself, with the sensor flag set once for the whole advance, and checks the state as
        here (the same message, the same time).
        """
        m, d = self._mj_model, self._mj_data
        opt = m.opt  # one wrapper for the three uses (each `m.opt` makes a new one)
        flags = opt.disableflags
        opt.disableflags = flags | _SENSOR_OFF
        try:
            if self._may_reach_surface(opt, d, nstep):
                for _ in range(nstep):
                    self._apply_surface()
                    mujoco.mj_step(m, d)
                self._apply_surface()
            else:
                mujoco.mj_step(m, d, nstep)
        finally:
            opt.disableflags = flags
        self._sensor_stale = True
        # A sum of floats is finite iff every term is (short of an overflow past 1e308, far
        # beyond the 1e10 at which MuJoCo itself resets a diverging state): a Python sum of
        # the 13 values, a fifth of the cost of isfinite arrays and their all().
        if not math.isfinite(sum(d.qpos.tolist()) + sum(d.qvel.tolist())):
            raise non_finite_state(d.time)

    def step(self, nstep: int = 1) -> None:
        """dm_control's entry point: advance `nstep` MuJoCo steps holding the current controls
        (`step_physics`). `odin_mj.sim.vehicle.VehiclePhysics`, the physics that owns ODIN's
        low-level loop, steps through that loop instead: the plant as the behaviors see it."""
        self.step_physics(nstep)

    def refresh_sensors(self) -> None:
        """Evaluate all sensors at the current state (one mj_forward) if anything moved since."""
        if self._sensor_stale:
            self.forward()

    def invalidate_sensors(self) -> None:
        """Mark the sensor readings stale (after editing the state by hand)."""
        self._sensor_stale = True

    def forward(self) -> None:  # noqa: D102 (dm_control's; also marks sensors fresh)
        super().forward()
        self._sensor_stale = False

    # ------------------------------------------------------------------ vehicle state
    # The navigation state comes from qpos/qvel, which are always current (the sensors of the
    # same names give identical values after a forward pass: tests/test_physics.py).
    def position_world(self) -> np.ndarray:
        """Hull centre in the world frame (m): the three slide joints."""
        return self.data.qpos[0:3].copy()

    def orientation_world(self) -> np.ndarray:
        """Body-to-world rotation as a unit quaternion (w, x, y, z): the ball joint."""
        return self.data.qpos[3:7].copy()

    def rotation_world(self) -> np.ndarray:
        """Body-to-world rotation matrix (3x3): columns are the body axes in world."""
        mat = np.empty(9)
        mujoco.mju_quat2Mat(mat, self._mj_data.qpos[3:7])
        return mat.reshape(3, 3)

    def euler_world(self) -> np.ndarray:
        """Roll, pitch, yaw (rad) of the body in the world frame, z-y-x convention."""
        return quat_to_euler(self.orientation_world())

    def velocity_world(self) -> np.ndarray:
        """Linear velocity of the hull centre in the world frame (m/s): the slides' rates."""
        return self.data.qvel[0:3].copy()

    def velocity_body(self) -> np.ndarray:
        """Linear velocity of the hull centre in the body frame (u, v, w; m/s)."""
        return self.rotation_world().T @ self._mj_data.qvel[0:3]

    def rates_body(self) -> tuple[list[float], np.ndarray]:
        """What the velocity controller measures, for the low-level loop's per-tick path:
        the six body rates (u, v, w, p, q, r) as Python floats, the same numbers as
        `velocity_body` and `angular_velocity_body`, and the orientation quaternion (a view
        of qpos: read it before the next step)."""
        d = self._mj_data
        return self.velocity_body().tolist() + d.qvel[3:6].tolist(), d.qpos[3:7]

    def angular_velocity_body(self) -> np.ndarray:
        """Angular velocity in the body frame (p, q, r; rad/s): the ball joint's rates."""
        return self.data.qvel[3:6].copy()

    def depth(self) -> float:
        """Depth of the hull centre below the water surface z = 0 (m, positive down)."""
        return float(-self.data.qpos[2])

    def navigation_sensors(self) -> dict[str, np.ndarray]:
        """The MJCF's own navigation sensors (after `refresh_sensors`), for cross-checks."""
        self.refresh_sensors()
        d = self.data.sensordata
        return {
            "position_world": d[self._pos].copy(),
            "orientation_world": d[self._quat].copy(),
            "velocity_body": d[self._vel].copy(),
            "angular_velocity_body": d[self._gyro].copy(),
        }

    # ------------------------------------------------------------------ sonar
    def sonar_ranges(self) -> np.ndarray:
        """Range (m) from each transducer to the first echo in its beam; np.inf if none.

        A beam's range is the shortest of its rays (the first echo). Rays that miss (MuJoCo's
        -1) and echoes beyond `SONAR_ECHO_LIMIT_M` are "no return" (np.inf).
        """
        self.refresh_sensors()
        rays = self.data.sensordata[self._sonar_rows]
        rays = np.where((rays < 0) | (rays > SONAR_ECHO_LIMIT_M), np.inf, rays)
        return rays.min(axis=1)

    def sonar_geometry_body(self) -> tuple[np.ndarray, np.ndarray]:
        """Transducer positions (8x3, m) and unit beam axes (8x3) in the body frame.

        Read from the compiled model (the transducer sites are children of body `odin`).
        """
        m = self.model.ptr
        sites = self._transducer_sites
        origins = m.site_pos[sites].copy()
        axes = np.empty((len(sites), 3))
        for k, s in enumerate(sites):
            mat = np.empty(9)
            mujoco.mju_quat2Mat(mat, m.site_quat[s])
            axes[k] = mat.reshape(3, 3)[:, 2]
        return origins, axes

    # ------------------------------------------------------------------ thrusters
    def set_thrust(self, command: np.ndarray) -> None:
        """Command the eight thrusters (N, along each thruster site's +z).

        The thrusters have a dead band d (`params.THRUST_DEAD_BAND`): a command c gives no
        thrust while |c| <= d and c - sign(c) d beyond (`thruster_dead_band`, applied here:
        MJCF cannot express it, so a plain-MuJoCo `ctrl` is the thrust itself, without one).
        MuJoCo clamps the thrust to the ctrlrange (the saturation: 9 N forward, 7 N reverse)
        and lags it (tau = 0.1 s). `ThrustAllocator.allocate` returns such commands.
        """
        values = np.asarray(command, dtype=float)
        if values.shape != (names.N_THRUSTERS,):
            raise ValueError(f"thrust must be 8 finite values in newtons, got {command!r}")
        self.set_thrust_values(values.tolist())

    def set_thrust_values(self, values: list[float]) -> None:
        """`set_thrust` of eight Python floats (what `ThrustAllocator.command_list` returns:
        the low-level loop's per-tick path)."""
        if len(values) != names.N_THRUSTERS or not all(map(math.isfinite, values)):
            raise ValueError(f"thrust must be 8 finite values in newtons, got {values!r}")
        d = params.THRUST_DEAD_BAND
        self._mj_data.ctrl[self._actuators] = [_dead_band(c, d) for c in values]

    @property
    def thruster_actuators(self) -> np.ndarray:
        """The eight thrusters' actuator ids, in `names.THRUSTERS` order: where `ctrl` holds the
        thrusts `set_thrust` writes (after the dead band). For the batched loop
        (`odin_mj.sim.batch`), which applies the dead band to N vehicles at once."""
        return self._actuators

    def thruster_forces(self) -> np.ndarray:
        """Thrust each thruster delivers now (N), after its first-order lag and any failure."""
        return self.data.actuator_force[self._actuators].copy()

    def set_thruster_failed(self, index: int, failed: bool = True) -> None:
        """Fail (or restore) thruster `index` (0-based): a failed thruster delivers no thrust."""
        if not 0 <= index < names.N_THRUSTERS:
            raise ValueError(f"thruster index must be in [0, 7], got {index}")
        a = self._actuators[index]
        self.model.ptr.actuator_gainprm[a, 0] = 0.0 if failed else self._nominal_gain[index]

    # ------------------------------------------------------------------ water
    def set_current_world(self, velocity: np.ndarray) -> None:
        """Set the water's velocity (m/s, world frame): MuJoCo's `option wind`.

        The hull's fluid model computes its drag on the velocity relative to the water, so an
        unpowered vehicle is carried along. The navigation velocity (`velocity_world`,
        `velocity_body`) stays relative to the ground, as a DVL or a position fix measures it.
        """
        velocity = np.asarray(velocity, dtype=float)
        if velocity.shape != (3,) or not np.isfinite(velocity).all():
            raise ValueError(f"current must be 3 finite values in m/s, got {velocity!r}")
        self._mj_model.opt.wind[:] = velocity

    def current_world(self) -> np.ndarray:
        """The water's velocity (m/s, world frame), `option wind`."""
        return self.model.ptr.opt.wind.copy()

    # ------------------------------------------------------------------ target
    def target_position_world(self) -> np.ndarray:
        """Centre of the target in the world frame (m)."""
        return self.data.mocap_pos[self._target_mocap].copy()

    def set_target_position_world(self, position: np.ndarray) -> None:
        """Place the (kinematic, mocap) target at `position` in the world frame (m)."""
        self._mj_data.mocap_pos[self._target_mocap] = position
        self._sensor_stale = True

    def target_position_body(self) -> np.ndarray:
        """Target centre relative to the hull centre, in the body frame (m): ground truth."""
        rel = self.target_position_world() - self.position_world()
        return self.rotation_world().T @ rel

    # ------------------------------------------------------------------ contacts
    @property
    def surroundings(self) -> HullSurroundings:
        """The geoms the hull can touch and the queries on them (``odin_mj.sim.clearance``)."""
        return self._surroundings

    def hull_contacts(self) -> int:
        """Number of active contacts between the hull and anything: the pool's walls and
        floor, and any other geom the model holds (``odin_mj.sim.clearance``)."""
        return self._surroundings.contacts(self._mj_data)

    def pool_faces_world(self) -> tuple[np.ndarray, np.ndarray]:
        """The pool's smooth faces as planes: a point on each (K x 3) and its unit normal into
        the water (K x 3), world frame: the four walls' inner faces, the floor and the water
        surface seen from below. From the compiled model (the pool is an axis-aligned box)."""
        m, d = self.model.ptr, self.data.ptr
        points, normals = [], []
        for g in self._pool_geoms:
            centre = d.geom_xpos[g].copy()
            if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
                points.append(centre)
                normals.append(d.geom_xmat[g].reshape(3, 3)[:, 2].copy())
                continue
            axis = int(np.argmin(m.geom_size[g]))  # the wall's thin axis
            inward = -np.sign(centre[axis])
            point = centre.copy()
            point[axis] += inward * m.geom_size[g][axis]
            normal = np.zeros(3)
            normal[axis] = inward
            points.append(point)
            normals.append(normal)
        surface = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, names.WATER_SURFACE_ECHO_GEOM)
        if surface >= 0:
            points.append(d.geom_xpos[surface].copy())
            normals.append(d.geom_xmat[surface].reshape(3, 3)[:, 2].copy())
        return np.array(points), np.array(normals)

    def hull_clearance_m(self) -> float:
        """Shortest distance (m) from the hull surface to every geom it can touch: the walls
        and the floor (their faces), and any other geom (MuJoCo's distance query); negative in
        penetration (``odin_mj.sim.clearance``)."""
        return self._surroundings.clearance_m(self._mj_data)

    def obstacle_clearance_m(self, point: np.ndarray) -> float:
        """Hull clearance (m) a hull centred at ``point`` (world) would have from every geom
        but the pool's walls and floor; np.inf in the empty pool."""
        return self._surroundings.obstacle_clearance_m(self._mj_data, point)

    def target_in_line_of_sight(self) -> bool:
        """Whether no geom the onboard camera draws lies between it and the target's centre
        (``mujoco.mj_ray``): the target is not hidden, whether or not it is in the frame."""
        return self._surroundings.line_of_sight(self._mj_data)


def quat_to_euler(quat: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (rad, z-y-x) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = quat
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.array([roll, pitch, yaw])
