"""Velocity controllers in the closed loop, and their handling of bad set-points."""

import numpy as np
import pytest

from odin_mj.sim.control import (
    MAX_SPEED_MPS,
    ControllerConfig,
    VehicleState,
    checked_setpoint,
    make_controller,
)
from odin_mj.sim.physics import OdinPhysics
from odin_mj.sim.vehicle import Vehicle

#: Documented step-response bounds (README "Low-level control"): 90 % rise time, healthy
#: and with thruster_1 failed.
RISE_TIME_S = {"adaptive": 3.0, "pid": 2.5}
RISE_TIME_FAILED_S = 4.5


def _step(controller: str, axis: int, failed: bool):
    vehicle = Vehicle(OdinPhysics.from_pool(), controller)
    if failed:
        vehicle.fail_thruster(0)
    vehicle.run(np.zeros(3), 2.0)
    setpoint = np.zeros(3)
    setpoint[axis] = 0.2 if axis < 2 else -0.15
    log = []
    vehicle.run(
        setpoint,
        15.0,
        lambda v: log.append(
            (v.physics.data.time, *v.physics.velocity_body(), *np.degrees(v.physics.euler_world()))
        ),
    )
    a = np.array(log)
    t = a[:, 0] - a[0, 0]
    ratio = a[:, 1 + axis] / setpoint[axis]
    t90 = t[np.argmax(ratio >= 0.9)] if (ratio >= 0.9).any() else np.inf
    overshoot = ratio.max() - 1.0
    attitude = np.abs(np.c_[a[:, 4:6], a[:, 6] - 90.0]).max()
    return t90, overshoot, ratio[-20:], attitude


@pytest.mark.parametrize("controller", ["adaptive", "pid"])
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_velocity_step_rise_overshoot_and_attitude_hold(controller, axis):
    t90, overshoot, tail, attitude = _step(controller, axis, failed=False)
    print(
        f"{controller} axis {axis}: t90 {t90:.2f} s, overshoot {overshoot:.1%}, "
        f"attitude {attitude:.2f} deg"
    )
    assert t90 <= RISE_TIME_S[controller]
    assert overshoot < 0.10
    assert attitude < 2.0
    np.testing.assert_allclose(tail, 1.0, atol=0.03)


@pytest.mark.parametrize("controller", ["adaptive", "pid"])
@pytest.mark.parametrize("axis", [0, 1])
def test_velocity_step_with_a_failed_horizontal_thruster_is_stable(controller, axis):
    t90, overshoot, tail, attitude = _step(controller, axis, failed=True)
    print(f"{controller} failed, axis {axis}: t90 {t90:.2f} s, overshoot {overshoot:.1%}")
    assert t90 <= RISE_TIME_FAILED_S
    assert overshoot < 0.25
    assert attitude < 2.0
    np.testing.assert_allclose(tail, 1.0, atol=0.05)  # settled: stable


def test_setpoint_nan_or_inf_is_refused_and_out_of_range_is_clamped():
    for bad in ([np.nan, 0, 0], [0, np.inf, 0], [0, 0]):
        with pytest.raises(ValueError):
            checked_setpoint(np.array(bad, dtype=float))
    np.testing.assert_allclose(
        checked_setpoint([5.0, -5.0, 0.1]), [MAX_SPEED_MPS, -MAX_SPEED_MPS, 0.1]
    )
    controller = make_controller("adaptive")
    state = VehicleState(np.zeros(3), np.zeros(3), np.array([1.0, 0, 0, 0]))
    with pytest.raises(ValueError):
        controller.wrench(np.array([np.nan, 0, 0]), state)
    with pytest.raises(ValueError):
        make_controller("bogus")


def test_controller_config_round_trips_to_dict():
    config = ControllerConfig()
    assert ControllerConfig(**config.to_dict()) == config


def _vectorised_adaptive_law(config: ControllerConfig, samples):
    """The adaptive law of odin_mj.sim.control's docstring written with numpy arrays, as the
    controller computed it before its per-call work moved to plain floats: the oracle that the
    float version gives the same numbers, bit for bit."""
    import mujoco

    dt = 1.0 / config.rate_hz
    theta, prev_ref, v_ref = np.zeros((6, 4)), np.zeros(6), np.zeros(3)
    k = np.array([config.k_s_linear] * 3 + [config.k_s_angular] * 3)
    gamma = np.array([config.gamma_linear] * 3 + [config.gamma_angular] * 3)
    gain = 1.0 - np.exp(-dt / config.reference_tau_s)
    h = config.heading_world
    desired = np.array([np.cos(h / 2), 0, 0, np.sin(h / 2)])
    phi, att, out = np.ones((6, 4)), np.empty(3), []
    for setpoint, state in samples:
        sp = np.clip(setpoint, -config.max_speed_mps, config.max_speed_mps)
        mujoco.mju_subQuat(att, desired, state.orientation_world)
        v_ref += (sp - v_ref) * gain
        ref = np.concatenate([v_ref, config.lambda_attitude * att])
        vel = np.concatenate([state.velocity_body, state.angular_velocity_body])
        s = ref - vel
        phi[:, 0] = (ref - prev_ref) / dt
        phi[:, 1] = ref
        phi[:, 2] = vel * np.abs(vel)
        prev_ref = ref
        out.append(k * s + (phi * theta).sum(axis=1))
        theta += dt * (gamma * phi * s[:, None] - config.sigma * theta)
    return np.array(out), theta


def test_the_adaptive_controller_computes_its_law_bit_for_bit():
    rng = np.random.default_rng(5)
    samples = []
    for _ in range(400):
        quat = np.array([np.cos(0.8), 0.0, 0.0, np.sin(0.8)]) + rng.normal(0, 0.05, 4)
        state = VehicleState(
            rng.normal(0, 0.2, 3), rng.normal(0, 0.1, 3), quat / np.linalg.norm(quat)
        )
        # Set-points inside and beyond the clamp, held for a few calls as the vehicle holds them.
        samples.append((rng.uniform(-0.5, 0.5, 3) if rng.random() < 0.2 else None, state))
    held = np.zeros(3)
    for i, (sp, state) in enumerate(samples):
        held = held if sp is None else sp
        samples[i] = (held, state)
    config = ControllerConfig()
    controller = make_controller("adaptive", config)
    got = np.array([controller.wrench(sp, state) for sp, state in samples])
    want, theta = _vectorised_adaptive_law(config, samples)
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(controller.estimates, theta)
    assert np.abs(theta).max() > 0.1, "the estimates must have moved"


def _heave_under_horizontal_steps(saturation: str, horizontal: bool) -> np.ndarray:
    """Heave velocity (m/s) at the end of each of 15 one-second periods in which the heave
    set-point alternates +-0.1 m/s every 3 periods and, with ``horizontal``, surge and sway
    jump to random set-points every period (as exploring x and y learners command them)."""
    vehicle = Vehicle(
        OdinPhysics.from_pool(), "adaptive", ControllerConfig(thrust_saturation=saturation)
    )
    vehicle.run(np.zeros(3), 10.0)
    rng = np.random.default_rng(0)
    heave = []
    for k in range(15):
        uv = rng.uniform(-MAX_SPEED_MPS, MAX_SPEED_MPS, 2) if horizontal else np.zeros(2)
        vehicle.run(np.array([*uv, 0.1 * (-1) ** (k // 3)]), 1.0)
        heave.append(vehicle.physics.velocity_body()[2])
    return np.array(heave)


def test_group_saturation_keeps_heave_free_of_the_horizontal_commands():
    """With one allocation scale for the whole wrench, saturated surge/sway steps also scale
    the heave force down, so the heave response depends on what x and y command; one scale
    per thruster group removes that coupling."""
    still = _heave_under_horizontal_steps("group", horizontal=False)
    np.testing.assert_array_equal(still, _heave_under_horizontal_steps("wrench", horizontal=False))
    coupled = np.abs(_heave_under_horizontal_steps("wrench", horizontal=True) - still).max()
    free = np.abs(_heave_under_horizontal_steps("group", horizontal=True) - still).max()
    print(f"heave deviation from the still case: whole-wrench {coupled:.4f}, per-group {free:.4f}")
    assert coupled > 0.03  # measured 0.06: comparable to the 0.1 m/s set-point
    assert free < 0.01  # measured 0.005


def test_the_saturation_mode_reaches_the_vehicle_from_every_command():
    from odin_mj.apps.trial import make_training_config
    from odin_mj.cli import build_parser
    from odin_mj.cli.faults import benchmark_config as _benchmark_config
    from odin_mj.cli.faults import mission_config as _mission_config
    from odin_mj.cli.train import train_config as _train_config
    from odin_mj.tasks.mission import make_physics

    parser = build_parser()
    train = parser.parse_args(["train", "mission", "--thrust-saturation", "group", "--out", "x"])
    cfg = _train_config(train, {})
    assert cfg.control_overrides == {"thrust_saturation": "group"}
    mission_config = make_training_config(cfg)
    assert mission_config.control.thrust_saturation == "group"
    assert make_physics(mission_config).vehicle.allocator.saturation == "group"
    # The default leaves a run's config as it was before the option existed.
    default = _train_config(parser.parse_args(["train", "mission", "--out", "x"]), {})
    assert default.control_overrides == {}
    for command in (["mission"], ["compare"]):
        args = parser.parse_args([*command, "--thrust-saturation", "group"])
        assert _mission_config(args).control.thrust_saturation == "group"
        assert _mission_config(parser.parse_args(command)).control == ControllerConfig()
    bench = parser.parse_args(["benchmark", "--thrust-saturation", "group"])
    assert _benchmark_config(bench).control.thrust_saturation == "group"
    assert _benchmark_config(parser.parse_args(["benchmark"])) is None
    with pytest.raises(SystemExit):
        parser.parse_args(["mission", "--thrust-saturation", "axis"])
