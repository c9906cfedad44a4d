"""Currents: MuJoCo's `option wind` carries ODIN, the random current process, and the velocity
controllers holding set-points and station against a current."""

import mujoco
import numpy as np
import pytest

from odin_mj.sim import names
from odin_mj.sim.current import (
    ConstantCurrent,
    CurrentConfig,
    OrnsteinUhlenbeckCurrent,
    make_current,
)
from odin_mj.sim.physics import OdinPhysics
from odin_mj.sim.vehicle import Vehicle


def test_wind_carries_the_unpowered_vehicle_at_the_currents_speed():
    """Plain MuJoCo: models/pool.xml with `opt.wind` = 0.1 m/s along world +y, thrusters off."""
    model = mujoco.MjModel.from_xml_path(str(names.POOL_XML))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    data.qpos[:3] = [0.0, -8.0, -4.0]  # room for the ~10 m it drifts
    model.opt.wind[:] = [0.0, 0.1, 0.0]
    reached = None
    for _ in range(int(120 / model.opt.timestep)):
        mujoco.mj_step(model, data)
        if reached is None and abs(data.qvel[1] - 0.1) <= 0.01:
            reached = data.time
    print(f"carried at {data.qvel[:3].round(4)} m/s after 120 s; within 0.01 from {reached:.0f} s")
    np.testing.assert_allclose(data.qvel[:3], [0.0, 0.1, 0.0], atol=0.01)
    assert reached is not None and reached < 120.0


def test_physics_layer_sets_and_reads_the_current():
    physics = OdinPhysics.from_pool()
    np.testing.assert_array_equal(physics.current_world(), 0.0)
    physics.set_current_world(np.array([0.05, -0.02, 0.0]))
    np.testing.assert_array_equal(physics.current_world(), [0.05, -0.02, 0.0])
    np.testing.assert_array_equal(physics.model.ptr.opt.wind, [0.05, -0.02, 0.0])
    for bad in ([np.nan, 0, 0], [0, 0]):
        with pytest.raises(ValueError):
            physics.set_current_world(np.array(bad, dtype=float))


def test_ornstein_uhlenbeck_current_is_seeded_and_has_its_stated_statistics():
    sigma, tau, dt = np.array([0.05, 0.02, 0.0]), 20.0, 1.0
    a = OrnsteinUhlenbeckCurrent([0.1, 0.0, 0.0], sigma, tau, seed=3)
    b = OrnsteinUhlenbeckCurrent([0.1, 0.0, 0.0], sigma, tau, seed=3)
    xs = np.array([a.reset()] + [a.step(dt) for _ in range(40000)])
    ys = np.array([b.reset()] + [b.step(dt) for _ in range(40000)])
    np.testing.assert_array_equal(xs, ys)
    a.reset()
    np.testing.assert_array_equal(a.step(dt), xs[1])  # reset restarts the same sequence
    np.testing.assert_allclose(xs.mean(axis=0), [0.1, 0.0, 0.0], atol=0.005)
    np.testing.assert_allclose(xs.std(axis=0), sigma, rtol=0.05)
    lag = int(tau / dt)
    dev = xs[:, 0] - xs[:, 0].mean()
    rho = (dev[:-lag] @ dev[lag:]) / (dev @ dev)
    print(f"OU: std {xs.std(axis=0).round(4)}, autocorrelation at tau {rho:.3f} (e^-1 = 0.368)")
    assert abs(rho - np.exp(-1)) < 0.05


def test_make_current_and_config_validation():
    assert isinstance(make_current(None), ConstantCurrent)
    np.testing.assert_array_equal(make_current(None).step(0.05), 0.0)
    constant = make_current(CurrentConfig(mean_world=(0.1, 0.0, 0.0)))
    assert isinstance(constant, ConstantCurrent)
    np.testing.assert_array_equal(constant.step(0.05), [0.1, 0.0, 0.0])
    random = make_current(CurrentConfig(mean_world=(0.1, 0.0, 0.0), sigma=0.02), seed=1)
    assert isinstance(random, OrnsteinUhlenbeckCurrent)
    np.testing.assert_array_equal(random.sigma, [0.02, 0.02, 0.0])  # scalar: horizontal only
    config = CurrentConfig(mean_world=(0.1, 0.0, 0.0), sigma=0.02)
    assert CurrentConfig(**config.to_dict()) == config
    for bad in (
        dict(mean_world=(0.1, 0.0)),
        dict(mean_world=(np.nan, 0.0, 0.0)),
        dict(sigma=-0.1),
        dict(tau_s=0.0),
    ):
        with pytest.raises(ValueError):
            CurrentConfig(**bad)


# (current world, set-point body): ODIN heads along world +y, so body x = world +y and body
# y = world -x. Station keeping across the heading, and surging against and with the current.
CASES = [
    ("station", [0.1, 0.0, 0.0], [0.0, 0.0, 0.0]),
    ("against", [0.0, -0.1, 0.0], [0.2, 0.0, 0.0]),
    ("along", [0.0, 0.1, 0.0], [0.2, 0.0, 0.0]),
    ("diagonal station", [0.07, 0.07, 0.0], [0.0, 0.0, 0.0]),
]


@pytest.mark.parametrize("controller", ["adaptive", "pid"])
@pytest.mark.parametrize("case, current, setpoint", CASES, ids=[c[0] for c in CASES])
def test_controllers_hold_setpoints_and_station_against_a_current(
    controller, case, current, setpoint
):
    """The controllers read the velocity over the ground (a DVL or position fix): against a
    0.1 m/s current they hold the set-point and, at zero, the station."""
    physics = OdinPhysics.from_pool()
    physics.data.qpos[:3] = [0.0, -6.0, -4.0]
    physics.forward()
    physics.set_current_world(np.array(current))
    vehicle = Vehicle(physics, controller)
    setpoint = np.array(setpoint, dtype=float)
    vehicle.run(setpoint, 30.0)  # transient: the controller learns / integrates the drag
    start = physics.position_world()
    log = []
    vehicle.run(setpoint, 30.0, lambda v: log.append(v.physics.velocity_body()))
    err = np.abs(np.array(log) - setpoint).max()
    moved = physics.position_world() - start
    expected = physics.rotation_world() @ setpoint * 30.0
    print(f"{controller} {case}: worst velocity error {err:.4f} m/s, off course {moved - expected}")
    assert err < 0.01
    np.testing.assert_allclose(moved, expected, atol=0.1)


def test_mission_applies_its_current_at_reset_and_every_control_tick():
    from odin_mj.perception.pipeline import PerceptionConfig
    from odin_mj.tasks.episode import make_environment
    from odin_mj.tasks.mission import MissionConfig

    still = make_environment(MissionConfig(perception=PerceptionConfig(ground_truth=True)))
    still.reset()
    np.testing.assert_array_equal(still.physics.current_world(), 0.0)
    still.task.close()
    config = MissionConfig(
        perception=PerceptionConfig(ground_truth=True),
        current=CurrentConfig(mean_world=(0.1, 0.0, 0.0), sigma=0.02),
    )
    env = make_environment(config, seed=4)
    env.reset()
    first = env.physics.current_world()
    env.step(np.zeros(3))
    second = env.physics.current_world()
    assert not np.array_equal(first, second) and second[2] == 0.0
    env.reset()  # the same seeded current again
    np.testing.assert_array_equal(env.physics.current_world(), first)
    env.task.close()


def test_cli_current_options_build_the_missions_current():
    from odin_mj.cli import build_parser
    from odin_mj.cli.faults import mission_config as _mission_config

    parser = build_parser()
    args = parser.parse_args(["mission", "--current", "0.1,0,-0.01", "--current-random", "0.02"])
    current = _mission_config(args).current
    assert current == CurrentConfig(mean_world=(0.1, 0.0, -0.01), sigma=0.02)
    assert _mission_config(parser.parse_args(["mission"])).current is None
    for bad in (["--current", "0.1,0"], ["--current", "a,b,c"], ["--current-random", "-1"]):
        with pytest.raises(SystemExit):
            parser.parse_args(["mission", *bad])
