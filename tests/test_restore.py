"""The restoration of the water's colour cast before the colour segmentation
(odin_mj/perception/restore.py, docs/water.md "Restoration")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from odin_mj.perception.pipeline import Perception, PerceptionConfig
from odin_mj.perception.restore import MAX_GAIN, RESTORATION_RANGES_M, WaterRestoration
from odin_mj.perception.water import WATER_LEVELS, WaterLevel
from odin_mj.sim.physics import OdinPhysics


def test_a_rung_undoes_the_water_at_its_own_range():
    level = WATER_LEVELS["pool"]
    rest = WaterRestoration(level)
    rng = np.random.default_rng(0)
    scene = rng.integers(0, 256, size=(12, 16, 3), dtype=np.uint8)
    c = np.array(level.beam_attenuation_per_m)
    for rung, d in enumerate(rest.ranges_m):
        distance = np.full(scene.shape[:2], d)
        # The water's own image formation (absorption and scattering over the ray) at d.
        seen = level.apply(scene, distance, np.zeros_like(distance))
        back = rest.restored(seen, rung).astype(float)
        # Exact up to the camera's rounding, which the restoration amplifies by 1 / t_c.
        tolerance = 0.5 * np.exp(c * d) + 0.5
        assert np.all(np.abs(back - scene) <= tolerance + 1e-9), d


def test_the_ladder_stops_where_the_gain_would_pass_the_limit():
    for name, level in WATER_LEVELS.items():
        if level.is_clear:
            with pytest.raises(ValueError, match="nothing to restore"):
                WaterRestoration(level)
            continue
        rest = WaterRestoration(level)
        c_max = max(level.beam_attenuation_per_m)
        kept = [d for d in RESTORATION_RANGES_M if math.exp(c_max * d) <= MAX_GAIN]
        assert rest.ranges_m == tuple(kept), name
        assert rest.luts.shape == (len(kept), 256, 1, 3)
    murky = WATER_LEVELS["murky"]
    assert WaterRestoration(murky, max_gain=1e6).ranges_m == RESTORATION_RANGES_M
    with pytest.raises(ValueError, match="no range"):
        WaterRestoration(murky, ranges_m=(30.0,))


def test_rungs_take_the_ranges_nearest_them_in_ratio():
    rest = WaterRestoration(WATER_LEVELS["pool"], ranges_m=(1.0, 2.0, 4.0))
    assert [rest.rung_of(r) for r in (0.1, 1.0, 1.41, 1.42, 2.0, 2.82, 2.83, 4.0, 5.65, 5.66)] == [
        0,
        0,
        0,
        1,
        1,
        1,
        2,
        2,
        2,
        -1,
    ]


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(ranges_m=()),
        dict(ranges_m=(2.0, 1.0)),
        dict(ranges_m=(1.0, math.nan)),
        dict(ranges_m=(-1.0, 2.0)),
        dict(max_gain=0.5),
        dict(max_gain=math.nan),
        dict(max_gain=math.inf),
        dict(min_saturation=300),
    ],
)
def test_bad_settings_are_refused(kwargs):
    with pytest.raises(ValueError):
        WaterRestoration(WATER_LEVELS["pool"], **kwargs)


def test_bad_types_are_refused():
    with pytest.raises(TypeError):
        WaterRestoration("pool")  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        WaterRestoration(WATER_LEVELS["pool"], min_saturation=150.0)  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        PerceptionConfig(water="pool", water_restoration="yes")  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        WaterRestoration(WaterLevel("clear"))


def _ahead(physics: OdinPhysics, metres: float) -> None:
    """The target straight ahead of the camera, `metres` from the hull centre."""
    rot = physics.rotation_world()
    physics.set_target_position_world(physics.position_world() + rot @ [metres, 0.0, 0.0])
    physics.forward()


def _detections(physics: OdinPhysics, water: str, restoration: bool):  # noqa: ANN202
    perception = Perception(physics, PerceptionConfig(water=water, water_restoration=restoration))
    try:
        frame = perception.render()
        return perception.detector.detect(frame), list(perception.detector.candidates(frame))
    finally:
        perception.close()


def test_the_restored_detector_sees_the_target_where_the_plain_one_cannot():
    physics = OdinPhysics.from_pool()  # the neutral keyframe: 13 m of water ahead
    _ahead(physics, 8.0)
    plain, _ = _detections(physics, "pool", False)
    restored, candidates = _detections(physics, "pool", True)
    assert plain is None  # red is gone at 8 m of the pool's water (docs/water.md)
    assert restored is not None and len(candidates) == 1
    u, v = restored.centroid_px
    assert math.hypot(u - 80.0, v - 60.0) < 4.0
    assert abs(restored.range_m - 8.0) < 0.8


def test_the_restored_detector_finds_nothing_without_the_target():
    physics = OdinPhysics.from_pool()
    physics.set_target_position_world(np.array([0.0, 0.0, -50.0]))  # under the floor
    physics.forward()
    for water in ("pool", "murky", "turbid", "dim"):
        det, candidates = _detections(physics, water, True)
        assert det is None and candidates == [], water


def test_clear_water_is_left_as_it_is():
    physics = OdinPhysics.from_pool()
    _ahead(physics, 5.0)
    perception = Perception(physics, PerceptionConfig(water_restoration=True))
    try:
        assert perception.detector.restoration is None
    finally:
        perception.close()
    plain, _ = _detections(physics, "clear", False)
    restored, _ = _detections(physics, "clear", True)
    assert plain is not None and restored is not None
    assert plain.centroid_px == restored.centroid_px
    assert np.array_equal(plain.position_body, restored.position_body)
