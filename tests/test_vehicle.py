"""The low-level loop's per-tick path (`Vehicle.advance` -> `Vehicle._tick`) against the public
steps it stands for, bit for bit, and its checks."""

import mujoco
import numpy as np
import pytest

from odin_mj.sim.control import ControllerConfig, VehicleState, checked_setpoint
from odin_mj.sim.physics import OdinPhysics, PhysicsError
from odin_mj.sim.vehicle import Vehicle, VehiclePhysics


def _public_control_step(vehicle: Vehicle) -> None:
    """One controller period through the public API: what `control_step` computed before it
    had a per-tick form (measure, `wrench`, `command_values`, `set_thrust`, step)."""
    state = VehicleState.from_physics(vehicle.physics)
    wrench = vehicle.controller.wrench(vehicle.setpoint_body, state)
    vehicle.physics.set_thrust(vehicle.allocator.command_values(wrench))
    vehicle.physics.step_physics(vehicle.substeps)


@pytest.mark.parametrize(
    ("controller", "saturation", "failed", "start_z"),
    [
        ("adaptive", "wrench", None, None),
        ("adaptive", "group", 2, None),
        ("pid", "wrench", None, None),
        ("pid", "group", 5, None),
        ("adaptive", "group", None, -0.45),  # the hull's top near the surface: one step at a time
    ],
)
def test_advance_steps_the_vehicle_exactly_as_the_public_steps_do(
    controller, saturation, failed, start_z
):
    config = ControllerConfig(thrust_saturation=saturation)
    fast = Vehicle(OdinPhysics.from_pool(), controller, config)
    slow = Vehicle(OdinPhysics.from_pool(), controller, config)
    for vehicle in (fast, slow):
        if failed is not None:
            vehicle.fail_thruster(failed)
        if start_z is not None:
            vehicle.physics.data.qpos[2] = start_z
            vehicle.physics.forward()
    rng = np.random.default_rng(11)
    saturated = surfaced = 0
    for _ in range(12):
        # Set-points inside and beyond the clamp (the allocator's saturation path included).
        setpoint = rng.uniform(-0.6, 0.6, 3)
        fast.setpoint_body = setpoint.copy()
        fast.advance(fast.substeps * 20)
        slow.setpoint_body = checked_setpoint(setpoint)
        for _ in range(20):
            _public_control_step(slow)
            saturated += slow.allocator.last_scale < 1.0
            surfaced += slow.physics.submerged_fraction() < 1.0
        for name in ("qpos", "qvel", "ctrl", "act", "qacc_warmstart"):
            np.testing.assert_array_equal(
                getattr(fast.physics.data, name), getattr(slow.physics.data, name), err_msg=name
            )
        if controller == "adaptive":
            np.testing.assert_array_equal(fast.controller.estimates, slow.controller.estimates)
    assert saturated > 0, "the run must reach the allocator's saturation path"
    if start_z is not None:
        assert surfaced > 0, "the run must reach the surface's step-by-step path"


def test_rates_body_are_the_navigation_accessors_bit_for_bit():
    vehicle = Vehicle(OdinPhysics.from_pool())
    vehicle.run(np.array([0.1, -0.05, 0.03]), 3.0)
    physics = vehicle.physics
    velocity, orientation = physics.rates_body()
    np.testing.assert_array_equal(velocity[:3], physics.velocity_body())
    np.testing.assert_array_equal(velocity[3:], physics.angular_velocity_body())
    np.testing.assert_array_equal(orientation, physics.orientation_world())
    assert np.abs(velocity[:3]).max() > 0.01, "the vehicle must be moving"


def test_the_per_tick_forms_refuse_what_the_public_ones_refuse():
    vehicle = Vehicle(OdinPhysics.from_pool())
    with pytest.raises(ValueError, match="6 finite values"):
        vehicle.allocator.command_list([0.0, 0.0, float("nan"), 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="6 finite values"):
        vehicle.allocator.command_list([0.0] * 5)
    with pytest.raises(ValueError, match="8 finite values"):
        vehicle.physics.set_thrust_values([0.0] * 7 + [float("inf")])
    with pytest.raises(ValueError, match="8 finite values"):
        vehicle.physics.set_thrust_values([0.0] * 9)
    vehicle.setpoint_body = np.array([0.1, np.nan, 0.0])
    with pytest.raises(ValueError, match="finite"):
        vehicle.advance(vehicle.substeps)


def test_a_diverging_state_raises_physics_error():
    physics = OdinPhysics.from_pool()
    m = physics.model.ptr
    # MuJoCo resets a diverging state itself (and warns) unless told not to.
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    physics.data.xfrc_applied[physics.model.name2id("odin", "body"), 0] = np.inf
    with pytest.raises(PhysicsError, match="non-finite state"):
        physics.step_physics(10)


def test_the_vehicle_physics_owns_its_loop_and_a_plain_physics_holds_its_controls():
    """The link is explicit: `VehiclePhysics.from_pool` makes its vehicle, whose loop its `step`
    runs (bit for bit `Vehicle.advance`); a `Vehicle` on a plain `OdinPhysics` attaches
    nothing to it, so that physics' `step` holds the controls."""
    config = ControllerConfig(thrust_saturation="group")
    owned = VehiclePhysics.from_pool(controller="pid", config=config)
    assert owned.vehicle.physics is owned and owned.vehicle.config is config
    separate = Vehicle(OdinPhysics.from_pool(), "pid", config)
    for v in (owned.vehicle, separate):
        v.setpoint_body = np.array([0.1, 0.0, -0.05])
    owned.step(2 * owned.vehicle.substeps)
    separate.advance(2 * separate.substeps)
    np.testing.assert_array_equal(owned.data.qpos, separate.physics.data.qpos)
    np.testing.assert_array_equal(owned.data.ctrl, separate.physics.data.ctrl)
    plain = separate.physics
    assert not hasattr(plain, "vehicle")
    ctrl = plain.data.ctrl.copy()
    plain.step(separate.substeps)  # no controller in the loop: the thrust commands stay
    np.testing.assert_array_equal(plain.data.ctrl, ctrl)
    with pytest.raises(RuntimeError, match="no vehicle"):
        owned.copy().step(owned.vehicle.substeps)  # dm_control's copy makes no vehicle
