"""Sensors as a pool has them, behind one switch (PerceptionConfig.realistic, CLI
--realistic-sensors): sonar blanking, steep echoes lost off smooth faces, range noise and lost
pings; camera turbidity and noise. The defaults stay the paper's ideal pool."""

import mujoco
import numpy as np
import pytest

from odin_mj.perception.pipeline import Perception, PerceptionConfig
from odin_mj.sim import names
from odin_mj.sim.physics import OdinPhysics


def _place(physics, position, yaw_deg=90.0):
    physics.data.qpos[:3] = position
    q = np.empty(4)
    mujoco.mju_euler2Quat(q, np.array([0.0, 0.0, np.radians(yaw_deg)]), "xyz")
    physics.data.qpos[3:7] = q
    physics.set_target_position_world(np.array([0.0, -9.0, -6.0]))  # out of the way
    physics.forward()


def test_defaults_are_the_ideal_pool_and_the_profile_is_documented():
    ideal = PerceptionConfig()
    assert ideal.sonar_noise_m == ideal.sonar_dropout == ideal.sonar_min_range_m == 0.0
    assert ideal.sonar_incidence_max_deg == 90.0 and ideal.sonar_steep_dropout == 0.0
    assert ideal.camera_turbidity == ideal.camera_noise_sigma == 0.0
    real = PerceptionConfig.realistic()
    assert real.sonar_noise_m == 0.03 and real.sonar_dropout == 0.02
    assert real.sonar_min_range_m == 0.3
    assert real.sonar_incidence_max_deg == 40.0 and real.sonar_steep_dropout == 0.9
    assert real.camera_turbidity == 0.5 and real.camera_noise_sigma == 3.0
    assert PerceptionConfig.realistic(sonar_dropout=0.2).sonar_dropout == 0.2
    for bad in (
        dict(sonar_steep_dropout=1.5),
        dict(sonar_min_range_m=-1.0),
        dict(sonar_incidence_max_deg=0.0),
        dict(camera_noise_sigma=-1.0),
    ):
        with pytest.raises(ValueError):
            PerceptionConfig(**bad)


def test_no_echo_inside_the_blanking_distance():
    physics = OdinPhysics.from_pool()
    right = names.SONARS.index("sonar_4")  # body -y = world +x with the pool heading
    _place(physics, [8.0 - 0.3 - 0.2, 0.0, -4.0])  # hull 0.2 m from the right wall
    ideal = Perception(physics, PerceptionConfig(ground_truth=True)).sense()
    blanked = Perception(
        physics, PerceptionConfig(ground_truth=True, sonar_min_range_m=0.3)
    ).sense()
    np.testing.assert_allclose(ideal.sonar_ranges[right], 0.2, atol=0.02)
    assert blanked.sonar_ranges[right] == np.inf


@pytest.mark.parametrize("yaw_off_deg, lost", [(20.0, False), (50.0, True)])
def test_steep_echoes_off_a_smooth_wall_are_lost(yaw_off_deg, lost):
    """The front beam meets the front wall 20 deg (kept) or 50 deg (lost) off its normal."""
    physics = OdinPhysics.from_pool()
    front = names.SONARS.index("sonar_1")
    _place(physics, [0.0, 8.0, -4.0], yaw_deg=90.0 + yaw_off_deg)
    config = PerceptionConfig(
        ground_truth=True, sonar_incidence_max_deg=40.0, sonar_steep_dropout=1.0
    )
    perception = Perception(physics, config)
    ideal = Perception(physics, PerceptionConfig(ground_truth=True)).sense().sonar_ranges
    ranges = perception.sense().sonar_ranges
    assert np.isfinite(ideal[front])
    assert (ranges[front] == np.inf) == lost
    # The echo off the floor, straight below, is never steep.
    down = names.SONARS.index("sonar_6")
    assert ranges[down] == ideal[down]


def test_realistic_sonar_is_noisy_but_seeded():
    physics = OdinPhysics.from_pool()
    _place(physics, [5.0, 0.0, -5.0])
    a = Perception(physics, PerceptionConfig.realistic(ground_truth=True), seed=3)
    b = Perception(physics, PerceptionConfig.realistic(ground_truth=True), seed=3)
    ideal = Perception(physics, PerceptionConfig(ground_truth=True)).sense().sonar_ranges
    ra = np.array([a.sense().sonar_ranges for _ in range(400)])
    rb = np.array([b.sense().sonar_ranges for _ in range(400)])
    np.testing.assert_array_equal(ra, rb)
    right = names.SONARS.index("sonar_4")
    seen = ra[:, right][np.isfinite(ra[:, right])]
    print(f"right sonar: lost {1 - len(seen) / 400:.3f}, noise {seen.std():.4f} m")
    np.testing.assert_allclose(seen.mean(), ideal[right], atol=0.01)
    np.testing.assert_allclose(seen.std(), 0.03, rtol=0.2)
    assert 0.0 < 1 - len(seen) / 400 < 0.06  # about 2 % of pings lost


def test_camera_noise_and_turbidity_change_the_image():
    physics = OdinPhysics.from_pool()
    physics.reset_to_neutral()
    physics.set_target_position_world(physics.position_world() + [0.0, 4.0, 0.0])
    physics.forward()
    clean = Perception(physics, PerceptionConfig())
    noisy = Perception(physics, PerceptionConfig(camera_noise_sigma=3.0))
    murky = Perception(physics, PerceptionConfig.realistic())
    try:
        f0 = clean.render().astype(float)
        f1 = noisy.render().astype(float)
        f2 = murky.render().astype(float)
        print(f"camera: noise std {np.std(f1 - f0):.2f}, turbid shift {np.mean(f2 - f0):.1f}")
        np.testing.assert_allclose(np.std(f1 - f0), 3.0, rtol=0.2)
        assert np.abs(np.mean(f2[..., 0] - f0[..., 0])) > 1.0  # red is absorbed / veiled
        # The target is still found in the realistic image at 4 m.
        assert murky.detect()[0] is not None
    finally:
        for p in (clean, noisy, murky):
            p.close()


def test_cli_realistic_sensors_flag_selects_the_realistic_profile():
    from odin_mj.cli import build_parser
    from odin_mj.cli.faults import mission_config as _mission_config
    from odin_mj.perception.pipeline import PerceptionConfig

    parser = build_parser()
    assert _mission_config(parser.parse_args(["compare"])).perception == PerceptionConfig()
    realistic = _mission_config(parser.parse_args(["compare", "--realistic-sensors"])).perception
    assert realistic == PerceptionConfig.realistic()
    faulty = _mission_config(
        parser.parse_args(["mission", "--realistic-sensors", "--sonar-dropout", "0.2"])
    ).perception
    assert faulty == PerceptionConfig.realistic(sonar_dropout=0.2)
