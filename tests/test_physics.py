"""Physics of models/pool.xml against closed forms, in plain MuJoCo (no force from Python).

Each test names the law it checks. Margins are printed (pytest -s) for the record.
"""

import mujoco
import numpy as np
import pytest

from odin_mj.sim import names, params
from odin_mj.sim.allocation import ThrustAllocator, thrust_matrix
from odin_mj.sim.physics import OdinPhysics, quat_to_euler


@pytest.fixture
def model_data():
    model = mujoco.MjModel.from_xml_path(str(names.POOL_XML))
    data = mujoco.MjData(model)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, names.NEUTRAL_KEY)
    mujoco.mj_resetDataKeyframe(model, data, key)
    mujoco.mj_forward(model, data)
    return model, data


def _body(model, name):
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)


def _quat(roll=0.0, pitch=0.0, yaw=np.pi / 2):
    q = np.empty(4)
    mujoco.mju_euler2Quat(q, np.array([roll, pitch, yaw]), "xyz")
    return q


def test_neutral_buoyancy_holds_position_and_attitude_for_60_s(model_data):
    model, data = model_data
    p0, q0 = data.qpos[:3].copy(), data.qpos[3:7].copy()
    for _ in range(int(60 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    drift = np.linalg.norm(data.qpos[:3] - p0)
    dq = np.empty(3)
    mujoco.mju_subQuat(dq, data.qpos[3:7], q0)
    print(f"neutral: drift {drift:.2e} m, attitude change {np.degrees(np.linalg.norm(dq)):.2e} deg")
    assert drift < 0.02
    assert np.degrees(np.linalg.norm(dq)) < 0.5


def test_hydrostatics_are_neutral_and_cb_is_bg_above_cg(model_data):
    model, data = model_data
    odin = _body(model, names.VEHICLE_BODY)
    np.testing.assert_allclose(model.body_subtreemass[odin], params.MASS, rtol=1e-4)
    com = data.subtree_com[odin]
    centre = data.xpos[odin]
    np.testing.assert_allclose(centre[2] - com[2], params.BG, rtol=1e-3)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_added_mass_acceleration_is_force_over_m_plus_half_rho_v(model_data, axis):
    """a = F / (m + m_A), m_A = 1/2 rho V, for a force through the centre of total inertia."""
    model, data = model_data
    odin = _body(model, names.VEHICLE_BODY)
    force = np.zeros(3)
    force[axis] = 20.0
    # Gravity acts on the dry mass (centre of gravity) and the added mass sits at the hull
    # centre, so a force with no rotational effect goes through their weighted centre.
    m_total = params.MASS + params.ADDED_MASS
    centre = data.xpos[odin]
    com = data.subtree_com[odin]
    point = (params.MASS * com + params.ADDED_MASS * centre) / m_total
    data.xfrc_applied[odin, :3] = force
    data.xfrc_applied[odin, 3:] = np.cross(point - data.xipos[odin], force)
    mujoco.mj_forward(model, data)
    measured = data.qacc[axis]
    expected = 20.0 / m_total
    print(f"added mass axis {axis}: {measured:.6f} vs {expected:.6f} m/s^2")
    np.testing.assert_allclose(measured, expected, rtol=0.02)
    np.testing.assert_allclose(data.qacc[3:6], 0.0, atol=1e-6)


def test_sphere_has_no_added_rotational_inertia(model_data):
    """Yaw torque about the vertical axis through the CG: alpha = tau / I_zz (dry inertia)."""
    model, data = model_data
    odin = _body(model, names.VEHICLE_BODY)
    data.xfrc_applied[odin, 3:] = [0.0, 0.0, 2.0]
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.qacc[5], 2.0 / params.INERTIA_CG, rtol=0.02)


def test_terminal_velocity_matches_linear_plus_quadratic_drag():
    physics = OdinPhysics.from_pool()
    allocator = ThrustAllocator(physics.model.ptr)
    force = 10.0
    physics.set_thrust(allocator.allocate(np.array([force, 0, 0, 0, 0, 0])))
    # 30 s is ~9 time constants M / (a + 2 b v) and stays clear of the front wall.
    physics.step_physics(int(30 / physics.model.opt.timestep))
    measured = physics.velocity_body()[0]
    expected = params.terminal_speed(force)
    print(f"terminal speed: {measured:.4f} vs {expected:.4f} m/s")
    np.testing.assert_allclose(measured, expected, rtol=0.03)


@pytest.mark.parametrize("tilt", ["roll", "pitch"])
def test_righting_moment_is_b_bg_sin_theta_and_decays(model_data, tilt):
    model, data = model_data
    theta = np.radians(20.0)
    data.qpos[3:7] = _quat(roll=theta) if tilt == "roll" else _quat(pitch=theta)
    data.qvel[:] = 0
    mujoco.mj_forward(model, data)
    # Generalised force on the ball joint from gravity and buoyancy (qfrc_passive holds
    # gravcomp; qfrc_bias at rest holds gravity).
    moment = (data.qfrc_passive - data.qfrc_bias)[3:6]
    expected = params.BUOYANCY * params.BG * np.sin(theta)
    print(f"righting ({tilt}): {np.linalg.norm(moment):.3f} vs {expected:.3f} N m")
    np.testing.assert_allclose(np.linalg.norm(moment), expected, rtol=0.02)
    # Released, the motion decays toward upright.
    angles = []
    for _ in range(int(30 / model.opt.timestep)):
        mujoco.mj_step(model, data)
        rpy = quat_to_euler(data.qpos[3:7])
        angles.append(abs(rpy[0]) + abs(rpy[1]))
    late = max(angles[-int(5 / model.opt.timestep) :])
    assert late < 0.2 * theta


def test_each_thruster_gives_the_wrench_of_its_site_frame(model_data):
    model, data = model_data
    odin = _body(model, names.VEHICLE_BODY)
    rot = data.xmat[odin].reshape(3, 3)
    for i, name in enumerate(names.THRUSTERS):
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
        data.act[:] = 0
        data.act[i] = 5.0  # thrust state (N), past the lag
        mujoco.mj_forward(model, data)
        axis_world = data.site_xmat[site].reshape(3, 3)[:, 2]
        force_world = 5.0 * axis_world
        torque_world = np.cross(data.site_xpos[site] - data.xpos[odin], force_world)
        np.testing.assert_allclose(data.qfrc_actuator[:3], force_world, atol=1e-9)
        np.testing.assert_allclose(data.qfrc_actuator[3:6], rot.T @ torque_world, atol=1e-9)


def test_allocation_then_apply_reproduces_the_wrench(model_data):
    model, data = model_data
    odin = _body(model, names.VEHICLE_BODY)
    rot = data.xmat[odin].reshape(3, 3)
    allocator = ThrustAllocator(model)
    rng = np.random.default_rng(0)
    for failed in (None, 0):
        if failed is not None:
            allocator.set_failed(failed)
        for _ in range(20):
            wrench = rng.uniform(-1, 1, 6) * [6, 6, 10, 1.5, 1.5, 2]
            u = allocator.thrusts(wrench)  # the thrusts (allocate adds the dead band)
            assert allocator.last_scale == 1.0
            if failed is not None:
                assert u[failed] == 0.0
            data.act[:] = u
            mujoco.mj_forward(model, data)
            applied = np.concatenate([rot.T @ data.qfrc_actuator[:3], data.qfrc_actuator[3:6]])
            np.testing.assert_allclose(applied, wrench, rtol=0.01, atol=1e-6)


def test_allocation_scales_the_whole_command_at_saturation(model_data):
    model, _ = model_data
    allocator = ThrustAllocator(model)
    wrench = np.array([60.0, 10.0, 0, 0, 0, 3.0])
    u = allocator.thrusts(wrench)
    assert allocator.last_scale < 1.0
    # Some thruster sits at its limit (forwards 9 N or in reverse 7 N), none beyond.
    assert np.all(u <= params.THRUST_FORWARD_MAX + 1e-9)
    assert np.all(u >= -params.THRUST_REVERSE_MAX - 1e-9)
    at_limit = np.isclose(u, params.THRUST_FORWARD_MAX) | np.isclose(u, -params.THRUST_REVERSE_MAX)
    assert at_limit.any()
    delivered = thrust_matrix(model) @ u
    # Same direction as requested: delivered = scale * wrench.
    np.testing.assert_allclose(delivered, allocator.last_scale * wrench, atol=1e-9)


#: The wrench rows each thruster group acts on: horizontal (Fx, Fy, Mz), vertical (Fz, Mx, My).
_HORIZONTAL_ROWS, _VERTICAL_ROWS = [0, 1, 5], [2, 3, 4]


@pytest.mark.parametrize("failed", [None, 0, 5])
def test_group_saturation_scales_each_thruster_group_on_its_own(model_data, failed):
    model, _ = model_data
    wrench_mode = ThrustAllocator(model)
    group_mode = ThrustAllocator(model, saturation="group")
    for a in (wrench_mode, group_mode):
        if failed is not None:
            a.set_failed(failed)
    rng = np.random.default_rng(3)
    # Within the limits the two modes are the same allocation, bit for bit.
    for _ in range(30):
        w = rng.uniform(-1, 1, 6) * [3, 3, 5, 0.5, 0.5, 1]
        assert group_mode.allocate(w).tolist() == wrench_mode.allocate(w).tolist()
    checked = 0
    for _ in range(200):
        # A horizontal request far beyond the limits (60 N in the plane), a vertical one well
        # inside them.
        w = rng.uniform(-1, 1, 6) * [1, 1, 6, 0.3, 0.3, 5]
        w[:2] *= 60.0 / np.linalg.norm(w[:2])
        t = group_mode.thrusts(w)
        assert np.all(t <= group_mode.upper + 1e-9) and np.all(t >= group_mode.lower - 1e-9)
        if failed is not None:
            assert t[failed] == 0.0
        delivered = group_mode.matrix @ t
        # Heave, roll and pitch are delivered whole; the horizontal part keeps its direction.
        np.testing.assert_allclose(delivered[_VERTICAL_ROWS], w[_VERTICAL_ROWS], atol=1e-9)
        scale = group_mode.last_scale
        assert 0.0 < scale < 1.0
        np.testing.assert_allclose(
            delivered[_HORIZONTAL_ROWS], scale * w[_HORIZONTAL_ROWS], atol=1e-9
        )
        # The whole-wrench mode scales the vertical part by the same factor as the horizontal.
        wrench_mode.thrusts(w)
        np.testing.assert_allclose(wrench_mode.last_scale, scale, rtol=1e-12)
        checked += 1
    assert checked == 200
    # Both groups saturated: each scales by its own factor, the vertical one independently.
    w = np.array([60.0, -20.0, 40.0, 0.5, -0.5, 2.0])
    delivered = group_mode.matrix @ group_mode.thrusts(w)
    s_h = np.linalg.norm(delivered[_HORIZONTAL_ROWS]) / np.linalg.norm(w[_HORIZONTAL_ROWS])
    s_v = np.linalg.norm(delivered[_VERTICAL_ROWS]) / np.linalg.norm(w[_VERTICAL_ROWS])
    np.testing.assert_allclose(delivered[_HORIZONTAL_ROWS], s_h * w[_HORIZONTAL_ROWS], atol=1e-9)
    np.testing.assert_allclose(delivered[_VERTICAL_ROWS], s_v * w[_VERTICAL_ROWS], atol=1e-9)
    assert s_v < 1.0 and s_h < 1.0 and not np.isclose(s_h, s_v)
    assert group_mode.last_scale == pytest.approx(min(s_h, s_v))


def test_an_unknown_saturation_mode_is_refused(model_data):
    from odin_mj.sim.control import ControllerConfig

    model, _ = model_data
    with pytest.raises(ValueError, match="saturation must be one of"):
        ThrustAllocator(model, saturation="axis")
    with pytest.raises(ValueError, match="thrust_saturation must be one of"):
        ControllerConfig(thrust_saturation="Group")


def test_thrusters_are_asymmetric_in_the_mjcf_and_dead_banded_in_the_physics_layer():
    from odin_mj.sim.allocation import thrust_range

    model = mujoco.MjModel.from_xml_path(str(names.POOL_XML))
    lower, upper = thrust_range(model)
    np.testing.assert_array_equal(lower, -params.THRUST_REVERSE_MAX)
    np.testing.assert_array_equal(upper, params.THRUST_FORWARD_MAX)
    physics = OdinPhysics.from_pool()
    d = params.THRUST_DEAD_BAND
    physics.set_thrust(np.array([0.9 * d, -0.9 * d, d + 0.1, -d - 0.1, 3.0, -3.0, 20.0, -20.0]))
    np.testing.assert_allclose(
        physics.data.ctrl, [0.0, 0.0, 0.1, -0.1, 3.0 - d, d - 3.0, 20.0 - d, d - 20.0]
    )
    physics.step_physics(int(2.0 / physics.model.opt.timestep))  # 20 lag time constants
    # MuJoCo saturates the rest: 20 N forwards gives 9 N, 20 N in reverse 7 N.
    np.testing.assert_allclose(
        physics.thruster_forces(), [0.0, 0.0, 0.1, -0.1, 3.0 - d, d - 3.0, 9.0, -7.0], atol=1e-6
    )


def test_the_dead_band_is_sign_c_times_max_abs_c_minus_d_bit_for_bit():
    """The physics layer applies the dead band to plain floats each controller period; it must
    give what the vectorised formula gives, signed zeros included."""
    from odin_mj.sim.physics import thruster_dead_band

    d = params.THRUST_DEAD_BAND
    rng = np.random.default_rng(2)
    c = np.concatenate(
        [rng.normal(0, 3, 5000), [0.0, -0.0, d, -d, np.nextafter(d, 1), -np.nextafter(d, 1)]]
    )
    want = np.sign(c) * np.maximum(np.abs(c) - d, 0.0)
    got = thruster_dead_band(c)
    np.testing.assert_array_equal(got, want)
    assert (np.signbit(got) == np.signbit(want)).all()
    assert thruster_dead_band(c.reshape(2, -1)).shape == (2, c.size // 2)
    physics = OdinPhysics.from_pool()
    for row in c[: 8 * 600].reshape(-1, 8):
        physics.set_thrust(row.tolist())  # a list, as the low-level loop passes it
        np.testing.assert_array_equal(
            physics.data.ctrl[physics._actuators], np.sign(row) * np.maximum(np.abs(row) - d, 0)
        )


def _delivered(allocator, u):
    """The wrench the thrusters deliver for commands u: dead band, then saturation."""
    from odin_mj.sim.physics import thruster_dead_band

    return allocator.matrix @ np.clip(thruster_dead_band(u), allocator.lower, allocator.upper)


def test_allocation_error_stays_within_1_percent_across_the_dead_band_and_near_saturation(
    model_data,
):
    """Wrenches from 1e-3 of the dead band to saturation, in random directions: what the
    dead-banded, saturating thrusters deliver stays within 1 % of the request. A dead-band-
    blind allocation (the thrusts commanded as they are) delivers nothing for the small ones."""
    model, _ = model_data
    allocator = ThrustAllocator(model)
    rng = np.random.default_rng(5)
    worst_small, worst_edge, blind_small = 0.0, 0.0, 0.0
    for _ in range(300):
        direction = rng.normal(size=6) * [1, 1, 1, 0.2, 0.2, 0.5]
        direction /= np.linalg.norm(direction)
        # Largest magnitude along this direction the thrusters can deliver.
        edge = allocator._max_scale(allocator._pinv @ (1e3 * direction)) * 1e3
        for magnitude in np.geomspace(1e-3 * params.THRUST_DEAD_BAND, 0.9 * edge, 12):
            w = magnitude * direction
            u = allocator.allocate(w)
            assert allocator.last_scale == 1.0
            err = np.linalg.norm(_delivered(allocator, u) - w) / magnitude
            worst_small = max(worst_small, err)
            if magnitude < params.THRUST_DEAD_BAND:
                blind = allocator.thrusts(w)
                blind_err = np.linalg.norm(_delivered(allocator, blind) - w) / magnitude
                blind_small = max(blind_small, blind_err)
        for fraction in (0.95, 0.99, 0.999, 1.0, 1.5):
            w = fraction * edge * direction
            u = allocator.allocate(w)
            delivered = _delivered(allocator, u)
            err = np.linalg.norm(delivered - min(fraction, 1.0) * edge * direction)
            worst_edge = max(worst_edge, err / np.linalg.norm(w))
    print(
        f"allocation: worst error {worst_small:.1e} (dead band to 90 % of saturation), "
        f"{worst_edge:.1e} (95-150 %, against the saturated wrench); "
        f"dead-band-blind: {blind_small:.0%}"
    )
    assert worst_small < 0.01
    assert worst_edge < 0.01
    assert blind_small > 0.5


def test_allocation_uses_the_null_space_at_asymmetric_saturation_and_survives_a_failure(
    model_data,
):
    model, _ = model_data
    allocator = ThrustAllocator(model)
    # Surge with some sway: the minimum-norm thrusts put thruster 2 at its 7 N reverse limit
    # while thruster 4 has 9 N forwards; pushing against each other moves load onto it.
    wrench = np.array([100.0, 30.0, 0.0, 0.0, 0.0, 0.0])
    u0 = allocator._pinv @ wrench
    plain = allocator._ratio_scale(u0.tolist(), list(range(names.N_THRUSTERS)))
    allocator.thrusts(wrench)
    print(f"saturation scale with the null space {allocator.last_scale:.4f}, without {plain:.4f}")
    assert allocator.last_scale > 1.1 * plain
    # With thruster 1 failed the horizontal group has no null space: the dead band is still
    # inverted exactly.
    allocator.set_failed(0)
    rng = np.random.default_rng(7)
    for _ in range(50):
        w = rng.normal(size=6) * [0.1, 0.1, 0.1, 0.01, 0.01, 0.03]
        u = allocator.allocate(w)
        assert u[0] == 0.0
        np.testing.assert_allclose(_delivered(allocator, u), w, atol=1e-9)


def test_allocated_thrust_through_mujoco_gives_the_wrench_inside_the_dead_band():
    physics = OdinPhysics.from_pool()
    allocator = ThrustAllocator(physics.model.ptr)
    odin = _body(physics.model.ptr, names.VEHICLE_BODY)
    rng = np.random.default_rng(6)
    for _ in range(20):
        wrench = rng.normal(size=6) * [0.2, 0.2, 0.2, 0.02, 0.02, 0.05]  # all below ~0.5 N
        physics.set_thrust(allocator.allocate(wrench))
        physics.data.act[:] = physics.data.ctrl  # past the lag
        physics.forward()
        rot = physics.data.xmat[odin].reshape(3, 3)
        f = physics.data.qfrc_actuator
        applied = np.concatenate([rot.T @ f[:3], f[3:6]])
        np.testing.assert_allclose(applied, wrench, atol=1e-6)


@pytest.mark.parametrize(
    "axis, thrust, start, force",
    [
        ("surge", [-7, -7, 7, 7, 0, 0, 0, 0], [0.0, -9.0, -4.0], params.SURGE_FORCE_MAX),
        ("sway", [7, -7, -7, 7, 0, 0, 0, 0], [6.0, 0.0, -4.0], params.SURGE_FORCE_MAX),
        ("heave up", [0, 0, 0, 0, 9, 9, 9, 9], [0.0, 0.0, -7.0], params.HEAVE_UP_FORCE_MAX),
        ("heave down", [0, 0, 0, 0, -7, -7, -7, -7], [0.0, 0.0, -1.0], params.HEAVE_DOWN_FORCE_MAX),
    ],
)
def test_full_thrust_gives_the_papers_top_speed(model_data, axis, thrust, start, force):
    """The paper: 0.2 m/s is 60 % of ODIN's maximum velocity, so 1/3 m/s. Full thrust along
    surge or sway must reach it, with at most 20 % to spare as the controller's margin
    (plain MuJoCo: the thrusters' ctrl alone)."""
    model, data = model_data
    data.qpos[:3] = start
    data.ctrl[:] = thrust  # at the ctrlrange: the reverse limit on the backward-pushing pair
    mujoco.mj_forward(model, data)
    for _ in range(int(15 / model.opt.timestep)):  # ~9 time constants at surge
        mujoco.mj_step(model, data)
    rot = data.xmat[_body(model, names.VEHICLE_BODY)].reshape(3, 3)
    v_body = rot.T @ data.qvel[:3]
    speed = np.linalg.norm(v_body)
    print(f"full thrust {axis}: {speed:.4f} m/s (body {np.round(v_body, 4)})")
    np.testing.assert_allclose(speed, params.terminal_speed(force), rtol=0.01)
    if axis in ("surge", "sway"):
        assert params.MAX_SPEED <= speed <= 1.2 * params.MAX_SPEED
    else:
        assert speed >= params.MAX_SPEED


def _place(physics, position, yaw=np.pi / 2):
    physics.data.qpos[:3] = position
    physics.data.qpos[3:7] = _quat(yaw=yaw)
    physics.set_target_position_world(np.array([0.0, -9.0, -0.5]))  # out of the way
    physics.forward()


def test_sonar_reads_geometric_distance_to_wall_and_floor():
    physics = OdinPhysics.from_pool()
    origins, axes = physics.sonar_geometry_body()
    # Facing the front wall (y = 10) from y = 8: sonar_1 looks along body x = world +y.
    _place(physics, [0.0, 8.0, -4.0])
    expected_front = 10.0 - (8.0 + origins[0][0])
    # Right wall (x = +8) seen by sonar_4 (body -y = world +x), from x = 6.
    _place(physics, [6.0, 0.0, -4.0])
    ranges_right = physics.sonar_ranges()
    _place(physics, [0.0, 8.0, -4.0])
    ranges_front = physics.sonar_ranges()
    _place(physics, [0.0, 0.0, -6.5])
    ranges_floor = physics.sonar_ranges()
    print(
        "sonar errors (m):",
        ranges_front[0] - expected_front,
        ranges_right[3] - 1.7,
        ranges_floor[5] - 1.2,
    )
    np.testing.assert_allclose(ranges_front[0], expected_front, atol=0.02)
    np.testing.assert_allclose(ranges_right[3], 8.0 - 6.0 - 0.3, atol=0.02)
    np.testing.assert_allclose(ranges_floor[5], 8.0 - 6.5 - 0.3, atol=0.02)


def test_no_sonar_ever_sees_its_own_hull():
    physics = OdinPhysics.from_pool()
    rng = np.random.default_rng(1)
    for _ in range(50):
        physics.data.qpos[:3] = [0.0, 0.0, -4.0]
        physics.data.qpos[3:7] = _quat(*rng.uniform(-np.pi, np.pi, 3))
        physics.set_target_position_world(np.array([0.0, -9.0, -0.5]))
        physics.forward()
        rays = physics.data.sensordata[physics._sonar_rows]
        hit = rays[rays >= 0]
        # The nearest pool surface is >= 3.7 m from any transducer at the pool centre.
        assert hit.size == 0 or hit.min() > 3.6


def test_reported_velocities_match_finite_differences():
    physics = OdinPhysics.from_pool()
    rng = np.random.default_rng(2)
    dt = physics.model.opt.timestep
    for _ in range(200):
        physics.set_thrust(rng.uniform(-8, 8, 8))
        p0 = physics.position_world()
        physics.step_physics(1)
        p1 = physics.position_world()
        fd = (p1 - p0) / dt
        # MuJoCo's implicit Euler: the position update uses the new velocity.
        np.testing.assert_allclose(physics.velocity_world(), fd, atol=1e-9)


def _random_run(seed, seconds=60.0):
    physics = OdinPhysics.from_pool()
    rng = np.random.default_rng(seed)
    traj = []
    for _ in range(int(seconds * 20)):
        physics.set_thrust(rng.uniform(-8, 8, 8))
        physics.step_physics(10)
        traj.append(physics.data.qpos.copy())
    return physics, np.array(traj)


def test_same_seed_same_trajectory_and_random_thrust_is_warning_free():
    physics, a = _random_run(3)
    _, b = _random_run(3)
    np.testing.assert_array_equal(a, b)
    assert np.isfinite(a).all()
    warnings = [w.number for w in physics.data.warning]
    assert sum(warnings) == 0, warnings


@pytest.mark.parametrize("path", [names.ODIN_XML, names.POOL_XML])
def test_model_compiles_alone_and_every_element_is_named(path):
    model = mujoco.MjModel.from_xml_path(str(path))
    kinds = {
        mujoco.mjtObj.mjOBJ_BODY: model.nbody,
        mujoco.mjtObj.mjOBJ_JOINT: model.njnt,
        mujoco.mjtObj.mjOBJ_GEOM: model.ngeom,
        mujoco.mjtObj.mjOBJ_SITE: model.nsite,
        mujoco.mjtObj.mjOBJ_CAMERA: model.ncam,
        mujoco.mjtObj.mjOBJ_LIGHT: model.nlight,
        mujoco.mjtObj.mjOBJ_MATERIAL: model.nmat,
        mujoco.mjtObj.mjOBJ_TEXTURE: model.ntex,
        mujoco.mjtObj.mjOBJ_ACTUATOR: model.nu,
        mujoco.mjtObj.mjOBJ_SENSOR: model.nsensor,
        mujoco.mjtObj.mjOBJ_KEY: model.nkey,
    }
    for kind, count in kinds.items():
        start = 1 if kind == mujoco.mjtObj.mjOBJ_BODY else 0  # the world body
        for i in range(start, count):
            assert mujoco.mj_id2name(model, kind, i), f"unnamed {kind.name} #{i} in {path.name}"


def test_model_matches_documented_parameters():
    model = mujoco.MjModel.from_xml_path(str(names.POOL_XML))
    for j in names.TRANSLATION_JOINTS:
        dof = model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)]
        np.testing.assert_allclose(model.dof_armature[dof], params.ADDED_MASS, rtol=1e-5)
        # No joint drag on the translations: it would act on the absolute velocity.
        assert model.dof_damping[dof] == 0.0 and model.dof_dampingpoly[dof, 0] == 0.0
    ball = model.jnt_dofadr[
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, names.ATTITUDE_JOINT)
    ]
    np.testing.assert_allclose(model.dof_armature[ball : ball + 3], 0.0)
    np.testing.assert_allclose(
        model.dof_damping[ball : ball + 3] + params.ROTATIONAL_DRAG_VISCOUS,
        params.ROTATIONAL_DRAG_LINEAR,
        rtol=1e-5,
    )
    np.testing.assert_allclose(
        model.dof_dampingpoly[ball : ball + 3, 0], params.ROTATIONAL_DRAG_QUADRATIC
    )
    np.testing.assert_allclose(model.opt.density, params.WATER_DENSITY)
    np.testing.assert_allclose(model.opt.viscosity, params.EFFECTIVE_VISCOSITY, rtol=1e-5)
    hull = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, names.HULL_GEOM)
    fluid = model.geom_fluid[hull]
    assert fluid[0] == 1.0  # fluidshape="ellipsoid"
    np.testing.assert_allclose(fluid[1:6], params.HULL_FLUIDCOEF)
    # The compiler's virtual mass of the sphere is V/2 per unit density: the Magnus term 0.5 V
    # cancels exactly the cross-term it generates.
    np.testing.assert_allclose(fluid[6:9], params.HULL_VOLUME / 2, rtol=1e-5)
    # Only the hull takes part in the fluid model: every other geom of the vehicle is off.
    for g in range(model.ngeom):
        if g != hull:
            assert model.geom_fluid[g, 0] == 0.0
    np.testing.assert_allclose(thrust_matrix(model)[:, :4][[0, 1]].sum(), 0.0, atol=1e-9)


def _push_at_hull_centre(model, data, force):
    """xfrc_applied acts at the body's centre of mass: shift it to the hull centre, where the
    fluid model's drag acts, so that the push alone turns nothing."""
    odin = _body(model, names.VEHICLE_BODY)
    data.xfrc_applied[odin, :3] = force
    data.xfrc_applied[odin, 3:] = np.cross(data.xpos[odin] - data.xipos[odin], force)


@pytest.mark.parametrize(
    "direction", [(0, 1, 0), (1, 1, 0), (1, 1, -1)], ids=["axis", "45deg", "diagonal"]
)
def test_drag_is_isotropic_and_along_the_relative_velocity(model_data, direction):
    """Quadratic + linear drag along the velocity: the same terminal speed whatever the
    direction, with the velocity along the force throughout (plain MuJoCo, no Python force
    but the push itself)."""
    model, data = model_data
    u = np.array(direction, dtype=float) / np.linalg.norm(direction)
    force = 10.0
    expected = params.terminal_speed(force)
    seconds = 24.0  # ~7 time constants (M / (a + 2 b v) = 3.2 s)
    # Centre the run on the pool's mid depth so that it stays in the water and off the walls.
    data.qpos[:3] = np.array([0.0, 0.0, -4.0]) - u * expected * seconds / 2
    mujoco.mj_forward(model, data)
    worst = 0.0
    for _ in range(int(seconds / model.opt.timestep)):
        _push_at_hull_centre(model, data, force * u)
        mujoco.mj_step(model, data)
        v = data.qvel[:3]
        if data.time > 0.5:
            worst = max(worst, np.degrees(np.arccos(np.clip(v @ u / np.linalg.norm(v), -1, 1))))
    speed = np.linalg.norm(data.qvel[:3])
    print(f"drag {direction}: {speed:.4f} vs {expected:.4f} m/s, worst angle {worst:.3f} deg")
    np.testing.assert_allclose(speed, expected, rtol=0.01)
    assert worst < 1.0


def test_moving_and_yawing_sphere_feels_no_side_force(model_data):
    """Potential flow gives a translating, spinning sphere no lift. MuJoCo's ellipsoid model
    applies an added-mass cross-term rho V/2 (v x w); the Magnus coefficient 0.5 cancels it."""
    model, data = model_data
    at_rest = data.qfrc_passive[:3].copy()  # the gravcomp buoyancy alone
    for v, w in [([0.3, 0.1, 0.0], [0.0, 0.0, 0.8]), ([0.0, 0.3, -0.1], [0.5, -0.3, 0.8])]:
        data.qvel[:3] = v
        data.qvel[3:6] = w
        mujoco.mj_forward(model, data)
        force = data.qfrc_passive[:3] - at_rest
        speed = np.linalg.norm(v)
        drag = params.DRAG_LINEAR * speed + params.DRAG_QUADRATIC * speed**2
        side = force - (force @ v) / speed**2 * np.asarray(v)
        print(f"yawing: drag {np.linalg.norm(force):.3f} N, side {np.linalg.norm(side):.2e} N")
        np.testing.assert_allclose(force, -drag * np.asarray(v) / speed, rtol=1e-4, atol=1e-4)
        assert np.linalg.norm(side) < 1e-4
    # Dynamically: pushed along world x while spinning about the vertical at ~0.5 rad/s, the
    # vehicle keeps to the x axis.
    mujoco.mj_resetDataKeyframe(model, data, 0)
    data.qpos[:3] = [-4.0, 0.0, -4.0]
    odin = _body(model, names.VEHICLE_BODY)
    for _ in range(int(20 / model.opt.timestep)):
        _push_at_hull_centre(model, data, np.array([10.0, 0.0, 0.0]))
        data.xfrc_applied[odin, 5] += 2.0  # yaw torque: spins the vehicle up
        mujoco.mj_step(model, data)
    rate = data.qvel[5]
    drift = np.degrees(np.arctan2(np.hypot(*data.qvel[1:3]), data.qvel[0]))
    print(f"yawing at {rate:.2f} rad/s: velocity {drift:.4f} deg off the push")
    assert abs(rate) > 0.3
    assert drift < 0.1


def test_navigation_accessors_equal_the_mjcf_sensors():
    physics = OdinPhysics.from_pool()
    rng = np.random.default_rng(4)
    for _ in range(20):
        physics.set_thrust(rng.uniform(-8, 8, 8))
        physics.step_physics(7)
        sensors = physics.navigation_sensors()
        np.testing.assert_allclose(sensors["position_world"], physics.position_world(), atol=1e-12)
        np.testing.assert_allclose(sensors["velocity_body"], physics.velocity_body(), atol=1e-12)
        np.testing.assert_allclose(
            sensors["angular_velocity_body"], physics.angular_velocity_body(), atol=1e-12
        )
        q, q_sensor = physics.orientation_world(), sensors["orientation_world"]
        np.testing.assert_allclose(abs(q @ q_sensor), 1.0, atol=1e-12)


# ---------------------------------------------------------------------- the water surface
def test_up_sonar_echoes_from_the_water_surface():
    from odin_mj.sim.render import scene_option

    physics = OdinPhysics.from_pool()
    up = names.SONARS.index("sonar_5")
    for depth in (1.0, 2.0, 4.0):
        _place(physics, [0.0, 0.0, -depth])
        ranges = physics.sonar_ranges()
        print(f"surface echo from {depth} m: {ranges[up]:.3f} m")
        np.testing.assert_allclose(ranges[up], depth - params.HULL_RADIUS, atol=0.02)
    # The echoing plane faces down, takes no contact and sits in a group no camera draws.
    model = physics.model.ptr
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, names.WATER_SURFACE_ECHO_GEOM)
    assert model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0
    assert scene_option().geomgroup[model.geom_group[g]] == 0
    np.testing.assert_allclose(
        physics.data.geom_xmat[g].reshape(3, 3)[:, 2], [0, 0, -1], atol=1e-12
    )


@pytest.mark.parametrize(
    "centre_z, fraction",
    [(-1.0, 1.0), (-0.3, 1.0), (-0.15, 0.84375), (0.0, 0.5), (0.15, 0.15625), (0.3, 0.0)],
)
def test_submerged_fraction_is_the_spherical_cap(centre_z, fraction):
    from odin_mj.sim.physics import submerged_fraction

    np.testing.assert_allclose(submerged_fraction(centre_z, params.HULL_RADIUS), fraction)


def test_physics_layer_reduces_the_buoyancy_above_the_surface(model_data):
    """Plain MuJoCo: the gravcomp buoyancy is the same 0.5 m above the water as at depth, so the
    vehicle hovers in the air. The physics layer applies f B, f the submerged fraction."""
    model, data = model_data
    data.qpos[:3] = [0.0, 0.0, 0.5]
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.qacc[:3], 0.0, atol=1e-9)  # plain MuJoCo: floats in air
    physics = OdinPhysics.from_pool()
    for z in (0.5, 0.0, -0.15):
        physics.data.qpos[:3] = [0.0, 0.0, z]
        physics.data.qvel[:] = 0.0
        physics.step_physics(1)
        f = physics.submerged_fraction()
        b = physics._buoyancy_body
        expected = -(1.0 - f) * params.BUOYANCY
        np.testing.assert_allclose(physics.data.xfrc_applied[b, 2], expected, rtol=1e-4)
        # Net vertical force on the vehicle: (f - 1) B, i.e. (f - 1) m g on the whole mass.
        m_total = params.MASS + params.ADDED_MASS
        np.testing.assert_allclose(
            physics.data.qacc[2], (f - 1.0) * params.BUOYANCY / m_total, rtol=0.02, atol=1e-3
        )
    physics.data.qpos[:3] = [0.0, 0.0, -4.0]
    physics.data.qvel[:] = 0.0
    physics.step_physics(1)  # back at depth: nominal values restored
    assert np.all(physics.data.xfrc_applied == 0.0)
    assert physics.model.ptr.geom_fluid[physics._hull_geom, 0] == 1.0


def test_released_above_the_surface_odin_falls_back_in_and_settles():
    physics = OdinPhysics.from_pool()
    physics.data.qpos[:3] = [0.0, 0.0, 0.5]  # hull centre 0.5 m above the water, 0.2 m clear
    physics.forward()
    depths = []
    for _ in range(int(120 / 0.05)):
        physics.step_physics(10)
        depths.append(physics.depth())
    depths = np.array(depths)
    entered = np.argmax(depths > params.HULL_RADIUS) * 0.05
    speed = np.linalg.norm(physics.velocity_world())
    tilt = np.degrees(np.abs(physics.euler_world()[:2])).max()
    print(f"release: under at {entered:.1f} s, depth {depths[-1]:.2f} m, speed {speed:.4f} m/s")
    assert entered < 5.0  # fully under water within seconds
    assert np.all(depths[int(10 / 0.05) :] > params.HULL_RADIUS)  # and it stays under
    assert depths.max() < 8.0 - params.HULL_RADIUS  # never reaches the floor
    assert speed < 0.01  # settled (neutral: it coasts to rest on the linear drag)
    assert tilt < 1.0


def test_a_positively_buoyant_odin_floats_with_the_right_cap_submerged():
    physics = OdinPhysics.from_pool()
    b = physics._buoyancy_body
    physics.model.ptr.body_gravcomp[b] *= 1.1  # 10 % positive
    physics._resolve_ids()
    physics.data.qpos[:3] = [0.0, 0.0, -2.0]
    physics.forward()
    fractions = []
    for k in range(int(200 / 0.05)):
        physics.step_physics(10)
        if k * 0.05 > 180.0:
            fractions.append(physics.submerged_fraction())
    mean = float(np.mean(fractions))
    print(f"floating: submerged fraction {mean:.4f} vs {1 / 1.1:.4f}")
    np.testing.assert_allclose(mean, 1 / 1.1, rtol=0.01)


@pytest.mark.parametrize("tilt_deg", [0.0, 10.0])
def test_perception_tells_the_surface_echo_from_an_obstacle(tilt_deg):
    """The up sonar's surface echo, placed with the depth sensor, is not an obstacle for
    Table I's codification (unless the filter is off); a wall's echo still is."""
    from odin_mj.perception.pipeline import Perception, PerceptionConfig

    physics = OdinPhysics.from_pool()
    _place(physics, [0.0, 0.0, -2.5])
    physics.data.qpos[3:7] = _quat(roll=np.radians(tilt_deg))
    physics.forward()
    on = Perception(physics, PerceptionConfig(ground_truth=True))
    off = Perception(physics, PerceptionConfig(ground_truth=True, surface_echo_filter=False))
    assert np.isfinite(on.sense().sonar_ranges[names.SONARS.index("sonar_5")])  # echo is there
    assert on.sense().obstacle.activation == 0.0
    assert off.sense().obstacle.activation > 0.4
    np.testing.assert_allclose(off.sense().obstacle.centre[2], 2.5, atol=0.1)
    # A wall 2 m to the right is still an obstacle with the filter on.
    _place(physics, [5.7, 0.0, -2.5])
    assert on.sense().obstacle.activation > 0.5
