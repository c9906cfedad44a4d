"""Random target paths from the pool's geometry, inside the paper's envelope."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from odin_mj.sim import names
from odin_mj.sim.physics import OdinPhysics
from odin_mj.tasks.pathgen import (
    PathGenConfig,
    PoolGeometry,
    generate_path,
    generate_paths,
    path_csv,
)
from odin_mj.tasks.paths import POOL_INTERIOR_BOUNDS, TARGET_RADIUS_M, TargetPath

CONFIG = PathGenConfig()


@pytest.fixture(scope="module")
def geometry() -> PoolGeometry:
    return PoolGeometry.from_model()


@pytest.fixture(scope="module")
def paths(geometry):
    return generate_paths(4, 7, CONFIG, geometry)


def _dense(path: TargetPath) -> np.ndarray:
    return path.position(np.linspace(0.0, path.period, int(path.period * 20), endpoint=False))


def test_geometry_is_read_from_the_model(geometry):
    # models/pool.xml: interior x in [-8, 8], y in [-10, 10], floor z = -8, surface z = 0;
    # the neutral keyframe at (0, -3, -4) heading world +y, so the side walls are across x.
    np.testing.assert_allclose(geometry.low, (-8.0, -10.0, -8.0), atol=1e-9)
    np.testing.assert_allclose(geometry.high, (8.0, 10.0, 0.0), atol=1e-9)
    np.testing.assert_allclose(geometry.bounds, POOL_INTERIOR_BOUNDS, atol=1e-9)
    np.testing.assert_allclose(geometry.start_position, (0.0, -3.0, -4.0), atol=1e-9)
    np.testing.assert_allclose(geometry.heading, (0.0, 1.0, 0.0), atol=1e-6)
    assert (geometry.lateral_axis, geometry.forward_axis) == (0, 1)
    np.testing.assert_allclose(geometry.start(), (0.0, 2.0, -4.0), atol=1e-6)


def test_paths_are_closed_in_bounds_and_within_the_speed_limit(paths, geometry):
    for g in paths:
        wp = g.path.waypoints
        np.testing.assert_allclose(wp[0, 1:], geometry.start(), atol=1e-3)  # 5 m ahead of ODIN
        np.testing.assert_array_equal(wp[-1, 1:], wp[0, 1:])  # closed
        # TargetPath's own checks pass again with the pool's bounds and 0.2 m/s.
        TargetPath.from_waypoints(wp, geometry.bounds, TARGET_RADIUS_M, 0.2)
        low, high = g.path.speed_range()
        assert low == pytest.approx(0.0, abs=1e-9)  # dwells: the target stops
        assert 0.15 < high <= 0.2  # section V: 0-0.2 m/s
        pos = _dense(g.path)
        assert np.all(pos >= np.array(geometry.low) + TARGET_RADIUS_M - 1e-9)
        assert np.all(pos <= np.array(geometry.high) - TARGET_RADIUS_M + 1e-9)
        assert CONFIG.period_s[0] <= g.path.period <= CONFIG.period_s[1]


def test_each_path_swings_to_a_side_wall_and_the_floor_within_the_envelope(paths, geometry):
    lat = geometry.lateral_axis
    for g in paths:
        pos = _dense(g.path)
        to_right = geometry.high[lat] - pos[:, lat]
        to_left = pos[:, lat] - geometry.low[lat]
        swing, other = (to_right, to_left) if g.wall_side > 0 else (to_left, to_right)
        assert 1.0 - 5e-3 <= swing.min() <= 1.8 + 5e-3  # the stated wall range
        assert other.min() > 1.8  # the other wall is never approached as closely
        assert 0.8 - 5e-3 <= (pos[:, 2] - geometry.low[2]).min() <= 1.5 + 5e-3  # floor range
        assert swing.min() == pytest.approx(g.wall_distance_m, abs=5e-3)
        # And back: much of the loop is away from both faces.
        assert np.mean((swing > 3.2) & (pos[:, 2] - geometry.low[2] > 3.2)) > 0.3


def test_both_side_walls_and_both_orders_occur(geometry):
    drawn = [generate_path(7, i, CONFIG, geometry) for i in range(4, 12)]
    assert {g.wall_side for g in drawn} == {-1, 1}
    assert {g.order for g in drawn} == {"wall-floor", "floor-wall"}


def test_generation_is_deterministic_per_seed(paths, geometry):
    again = generate_path(7, 2, CONFIG, geometry)
    np.testing.assert_array_equal(again.path.waypoints, paths[2].path.waypoints)
    other = generate_path(8, 2, CONFIG, geometry)
    assert not np.array_equal(other.path.waypoints, paths[2].path.waypoints)
    assert len({g.path.period for g in paths}) == len(paths)  # distinct paths


def test_csv_round_trip(paths, tmp_path):
    file = tmp_path / "p.csv"
    file.write_text(path_csv(paths[0].path))
    assert file.read_text().splitlines()[0] == "t,x,y,z"
    loaded = TargetPath.from_csv(file)  # the shipped format, shipped limits
    np.testing.assert_allclose(loaded.waypoints, paths[0].path.waypoints, atol=1e-9)


def test_a_smaller_pool_in_the_model_is_picked_up():
    physics = OdinPhysics.from_pool()
    m = physics.model.ptr
    right = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "wall_right")
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, names.FLOOR_GEOM)
    m.geom_pos[right, 0] -= 1.0  # the right wall at x = 7
    m.geom_pos[floor, 2] += 0.5  # the floor at z = -7.5
    geometry = PoolGeometry.from_physics(physics)
    assert geometry.high[0] == pytest.approx(7.0)
    assert geometry.low[2] == pytest.approx(-7.5)
    for index in range(3):
        g = generate_path(3, index, CONFIG, geometry)
        pos = _dense(g.path)
        assert pos[:, 0].max() <= 7.0 - 1.0 + 5e-3
        assert 0.8 - 5e-3 <= (pos[:, 2] + 7.5).min() <= 1.5 + 5e-3
        if g.wall_side > 0:
            assert 7.0 - pos[:, 0].max() == pytest.approx(g.wall_distance_m, abs=5e-3)


def test_config_rejects_an_impossible_envelope():
    with pytest.raises(ValueError, match="low <= high"):
        PathGenConfig(wall_distance_m=(1.8, 1.0))
    with pytest.raises(ValueError, match="along_face_margin_m"):
        PathGenConfig(along_face_margin_m=1.5)
