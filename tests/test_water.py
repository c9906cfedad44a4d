"""Murky water and light (docs/water.md): the levels are checked, `clear` draws today's image,
the water's laws hold (Beer-Lambert per channel toward the veiling light, the fog's exp(-b z)),
a camera's fog and light stay its own, and the recall curve runs on a tiny grid."""

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from odin_mj.apps.detector_range import RangeRecipe, detector_range
from odin_mj.perception.pipeline import Perception, PerceptionConfig
from odin_mj.perception.water import (
    PURE_WATER_ABSORPTION_PER_M,
    VISIBILITY_CONSTANT,
    WATER_LEVELS,
    WaterLevel,
    water_attenuation,
    water_level,
)
from odin_mj.sim import names
from odin_mj.sim.physics import OdinPhysics
from odin_mj.sim.render import CameraRenderer, SceneLook, onboard_camera, scene_option


def _pool(ahead_m: float = 4.0, offset: tuple = (0.0, 0.0, 0.0)) -> OdinPhysics:
    physics = OdinPhysics.from_pool()
    physics.data.qpos[:3] += offset
    physics.forward()
    physics.set_target_position_world(physics.position_world() + [0.3, ahead_m, 0.2])
    physics.forward()
    return physics


def _reference(physics: OdinPhysics) -> np.ndarray:
    """What a plain mujoco.Renderer of the model draws for the onboard camera."""
    renderer = mujoco.Renderer(physics.model.ptr, 120, 160)
    renderer.update_scene(
        physics.data.ptr, names.FRONT_CAMERA, scene_option((names.VEHICLE_GEOM_GROUP,))
    )
    try:
        return renderer.render()
    finally:
        renderer.close()


# -- the levels ---------------------------------------------------------------------------------


def test_levels_and_their_settings_are_checked():
    with pytest.raises(ValueError, match="one of clear, pool, murky, turbid, dim"):
        water_level("muddy")
    with pytest.raises(ValueError, match="water level must be one of"):
        PerceptionConfig(water="muddy")
    with pytest.raises(ValueError, match="water level must be one of"):
        water_level(3)  # type: ignore[arg-type]
    for bad in (math.nan, -0.1, math.inf):
        with pytest.raises(ValueError, match="scattering_per_m"):
            WaterLevel("x", scattering_per_m=bad)
        with pytest.raises(ValueError, match="absorption_per_m"):
            WaterLevel("x", absorption_per_m=(0.1, bad, 0.1))
        with pytest.raises(ValueError, match="light"):
            WaterLevel("x", light=bad)
    with pytest.raises(TypeError, match="must be a number"):
        WaterLevel("x", scattering_per_m="0.1")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"\(R, G, B\)"):
        WaterLevel("x", absorption_per_m=(0.1, 0.1))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="non-empty name"):
        WaterLevel("")
    for bad in (0.0, -1.0, math.nan, 1000.0):
        with pytest.raises(ValueError, match="visibility_m"):
            WaterLevel.from_visibility("x", bad)
    with pytest.raises(ValueError, match="fog_rgb"):
        SceneLook(fog_rgb=(0.1, 1.2, 0.1), fog_density_per_m=0.2)
    with pytest.raises(ValueError, match="density"):
        SceneLook(fog_rgb=(0.1, 0.2, 0.1), fog_density_per_m=0.0)
    with pytest.raises(ValueError, match="light_scale"):
        SceneLook(light_scale=math.nan)
    # One way in for the water: a level and the realistic profile's turbidity do not combine.
    with pytest.raises(ValueError, match="choose one"):
        PerceptionConfig(water="murky", camera_turbidity=0.5)
    murky = PerceptionConfig.realistic(water="murky")
    assert murky.camera_turbidity == 0.0 and murky.camera_noise_sigma == 3.0
    assert murky == PerceptionConfig.realistic().in_water("murky")
    assert PerceptionConfig.realistic().in_water("clear") == PerceptionConfig.realistic()


def test_levels_follow_their_visibility_over_pure_water():
    """b = 4.6 / visibility - a(550 nm) on Pope and Fry's pure water; the veil is half a white
    surface times b / c per channel, times the light."""
    assert WATER_LEVELS["clear"].is_clear and WATER_LEVELS["clear"].scene_look() is None
    for name, visibility in (("pool", 25.0), ("murky", 10.0), ("turbid", 4.0), ("dim", 25.0)):
        level = WATER_LEVELS[name]
        assert level.absorption_per_m == PURE_WATER_ABSORPTION_PER_M
        np.testing.assert_allclose(level.visibility_m, visibility, rtol=1e-12)
        np.testing.assert_allclose(
            level.beam_attenuation_per_m[1], VISIBILITY_CONSTANT / visibility, rtol=1e-12
        )
        c = np.array(level.beam_attenuation_per_m)
        np.testing.assert_allclose(
            level.veiling_rgb, 0.5 * level.light * level.scattering_per_m / c, rtol=1e-12
        )
    assert WATER_LEVELS["dim"].light == 0.25


def test_absorption_follows_beer_lambert_per_channel_toward_the_veil():
    """With no fog drawn (depth 0), a pixel at distance d is J exp(-c d) + B (1 - exp(-c d)),
    each channel; the distance from the veil shrinks with d, red fastest."""
    level = WATER_LEVELS["murky"]
    colour = np.array([230, 40, 40], dtype=np.uint8)
    d = np.linspace(0.0, 15.0, 31)
    rgb = np.broadcast_to(colour, (1, d.size, 3)).copy()
    out = level.apply(rgb, d[None, :], np.zeros((1, d.size))).astype(float)[0]
    c = np.array(level.beam_attenuation_per_m)
    veil = 255.0 * np.array(level.veiling_rgb)
    t = np.exp(-np.outer(d, c))
    np.testing.assert_allclose(out, colour * t + veil * (1 - t), atol=0.5)
    gap = np.abs(out - veil)
    assert np.all(np.diff(gap, axis=0) <= 1.0)  # toward the veil, rounding aside
    assert gap[10, 0] / gap[0, 0] < gap[10, 1] / gap[0, 1]  # red goes first
    # The fog's share (depth z) is left out: only absorption over d and scattering over d - z.
    same = level.apply(rgb, d[None, :], d[None, :]).astype(float)[0]
    ta = np.exp(-np.outer(d, level.absorption_per_m))
    np.testing.assert_allclose(same, colour * ta + veil * (1 - ta), atol=0.5)
    with pytest.raises(ValueError, match="depth <= distance"):
        level.apply(rgb, d[None, :], d[None, :] + 1.0)
    with pytest.raises(ValueError, match="depth <= distance"):
        level.apply(rgb, np.full((1, d.size), math.nan), np.zeros((1, d.size)))
    with pytest.raises(ValueError, match="must be"):
        level.apply(rgb, d, d)


# -- the renderer -------------------------------------------------------------------------------


def test_clear_water_draws_todays_image_bit_for_bit():
    """`clear` runs none of the water model: the frame is the plain renderer's, and the
    realistic profile's is still its one-distance filter of it."""
    physics = _pool()
    reference = _reference(physics)
    default = Perception(physics, PerceptionConfig())
    clear = Perception(physics, PerceptionConfig(water="clear"))
    realistic = Perception(physics, PerceptionConfig.realistic(), seed=3)
    try:
        assert np.array_equal(default.render(), reference)
        assert np.array_equal(clear.render(), reference)
        distance = float(np.linalg.norm(physics.target_position_body()))
        expected = water_attenuation(reference, distance, 0.5, np.random.default_rng(3), 3.0)
        assert np.array_equal(realistic.render(), expected)
        assert default.camera.look is None and clear.camera.look is None
    finally:
        for p in (default, clear, realistic):
            p.close()


def test_depth_read_with_the_frame_matches_mujoco_renderers_depth():
    physics = _pool()
    camera = onboard_camera(physics)
    try:
        rgb, depth = camera.render_with_depth()
        assert np.array_equal(rgb, camera.render())  # the readback leaves the colour alone
        reference = camera.depth()  # mujoco.Renderer's depth mode
        drawn = reference < 50.0  # the skybox is drawn in colour mode only
        assert drawn.mean() > 0.8
        # The water surface is transparent: drawn in colour without depth, so the frame's
        # depth reads the skybox beyond it, where the depth mode has the surface; the surface
        # plane's depth fills it in (what the water model uses).
        surface = camera.plane_depth(0.0)
        through = depth > surface
        assert 0.05 < through.mean() < 0.5  # this pose looks up at the surface in part
        opaque = drawn & ~through
        np.testing.assert_allclose(depth[opaque], reference[opaque], rtol=1e-5)
        capped = np.minimum(depth, surface)
        np.testing.assert_allclose(capped[drawn], reference[drawn], rtol=1e-4)
        centre = physics.target_position_body() - camera_offset(physics)
        # The target's nearest point along the camera axis: its centre's axis depth less its
        # radius (the sphere's tangent plane there faces the camera, so the pixels' minimum
        # finds it within the grid's error).
        red = (rgb[..., 0] > 150) & (rgb[..., 1] < 80)
        assert red.sum() > 50
        np.testing.assert_allclose(depth[red].min(), centre[0] - 0.25, atol=0.02)
        assert np.all(camera.ray_per_depth >= 1.0)
    finally:
        camera.close()


def camera_offset(physics: OdinPhysics) -> np.ndarray:
    m = physics.model.ptr
    return m.cam_pos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, names.FRONT_CAMERA)]


def test_fog_keeps_exp_minus_b_z_of_each_fragment():
    """MuJoCo's fog in OpenGL's exponential mode: toward black, a fragment at camera-axis
    depth z keeps exp(-b z) of its colour (8-bit rounding aside)."""
    physics = _pool(ahead_m=30.0)  # the target out of the way, behind the front wall
    camera = onboard_camera(physics)
    try:
        clear, depth = camera.render_with_depth()
        camera.set_look(SceneLook(fog_rgb=(0.0, 0.0, 0.0), fog_density_per_m=0.1))
        fogged = camera.render()
        # Opaque surfaces only: a pixel seen through the transparent water surface blends two
        # fragments at two depths.
        opaque = depth < camera.plane_depth(0.0)
    finally:
        camera.close()
    bright = (depth < 50.0) & (clear[..., 2] > 100) & opaque
    expected = clear[..., 2][bright] * np.exp(-0.1 * depth[bright])
    np.testing.assert_allclose(fogged[..., 2][bright], expected, atol=1.5)
    assert bright.sum() > 5000


def test_fog_and_light_stay_with_their_camera():
    """Two vehicles (two models): one camera in murky water, dimmed; the other's frames stay
    the plain renderer's before and after, and the models are unchanged. Cameras in the same
    water share a context; a clear camera never shares a fogged one."""
    a, b = _pool(), _pool(offset=(0.5, 0.0, 0.3))
    before_b = _reference(b)
    fog_before = (a.model.ptr.vis.rgba.fog.copy(), a.model.ptr.vis.map.fogend)
    light_before = a.model.ptr.light_diffuse.copy(), a.model.ptr.vis.headlight.diffuse.copy()
    murky = Perception(a, PerceptionConfig(water="murky"))
    plain_a = onboard_camera(a)
    plain_b = onboard_camera(b)
    also_murky = onboard_camera(b)
    try:
        clear_a = plain_a.render()
        murky_frame = murky.render()
        assert murky.camera.look == WATER_LEVELS["murky"].scene_look()
        assert not np.array_equal(murky_frame, clear_a)
        assert np.array_equal(plain_b.render(), before_b)
        assert np.array_equal(plain_a.render(), clear_a)
        assert np.array_equal(plain_a.render(), _reference(a))
        assert murky.camera._context is not plain_a._context
        also_murky.set_look(murky.camera.look)
        assert also_murky._context is murky.camera._context
        assert not np.array_equal(also_murky.render(), before_b)
        assert np.array_equal(plain_b.render(), before_b)
        np.testing.assert_array_equal(a.model.ptr.vis.rgba.fog, fog_before[0])
        assert a.model.ptr.vis.map.fogend == fog_before[1]
        np.testing.assert_array_equal(a.model.ptr.light_diffuse, light_before[0])
        np.testing.assert_array_equal(a.model.ptr.vis.headlight.diffuse, light_before[1])
        # Light alone: the model's context, a darker frame, the others untouched.
        dim = CameraRenderer(a, names.FRONT_CAMERA, look=SceneLook(light_scale=0.25))
        dim_frame = dim.render()
        assert dim._context is plain_a._context
        assert dim_frame.mean() < 0.6 * clear_a.mean()
        assert np.array_equal(plain_a.render(), clear_a)
        dim.set_look(None)
        assert np.array_equal(dim.render(), plain_a.render())
        dim.close()
    finally:
        for camera in (plain_a, plain_b, also_murky):
            camera.close()
        murky.close()


def test_murkier_water_hides_the_target_sooner():
    physics = _pool(ahead_m=6.0)
    seen = {}
    for name in ("clear", "pool", "turbid"):
        perception = Perception(physics, PerceptionConfig(water=name))
        try:
            seen[name] = perception.detector.detect(perception.render()) is not None
        finally:
            perception.close()
    assert seen == {"clear": True, "pool": False, "turbid": False}


# -- the recall curve and the command line -----------------------------------------------------


def test_recall_curve_on_a_tiny_grid():
    recipe = RangeRecipe(ranges_m=(2.0, 12.0), samples=3, absent=2, levels=("clear", "turbid"))
    result = detector_range(recipe)
    clear, turbid = result["levels"]["clear"], result["levels"]["turbid"]
    assert [b["range_m"] for b in clear["bins"]] == [2.0, 12.0]
    assert clear["bins"][0]["recall"] == 1.0 and clear["bins"][0]["false_positive_rate"] == 0.0
    assert clear["bins"][0]["range_error_median_m"] < 0.05
    assert turbid["bins"][1]["recall"] == 0.0 and turbid["bins"][1]["range_error_median_m"] is None
    assert turbid["recall_below_half_from_m"] in (2.0, 12.0)
    assert clear["absent_false_positive_rate"] == 0.0
    assert tuple(result["recipe"]["levels"]) == ("clear", "turbid")
    for bad in (
        dict(ranges_m=(0.5,)),
        dict(ranges_m=(math.nan,)),
        dict(samples=0),
        dict(absent=-1),
        dict(seed=1.5),
        dict(levels=("muddy",)),
        dict(levels=()),
        dict(gate_px=math.nan),
    ):
        with pytest.raises(ValueError):
            RangeRecipe(**bad)


def test_water_option_reaches_the_mission_and_the_benchmark():
    from odin_mj.cli import build_parser
    from odin_mj.cli.faults import benchmark_config, mission_config
    from odin_mj.cli.mission import perception_options

    def config(args):  # noqa: ANN001, ANN202
        make = mission_config if args.command == "mission" else benchmark_config
        return perception_options(make(args), args)

    parser = build_parser(only=("mission", "benchmark", "detector"))
    args = parser.parse_args(["mission", "--water", "turbid"])
    assert config(args).perception == PerceptionConfig(water="turbid")
    args = parser.parse_args(["mission", "--realistic-sensors", "--water", "murky"])
    assert config(args).perception == PerceptionConfig.realistic(water="murky")
    args = parser.parse_args(["benchmark"])
    assert args.water == "clear" and config(args) is None
    args = parser.parse_args(["benchmark", "--water", "dim", "--target-gate"])
    assert config(args).perception == PerceptionConfig(water="dim", target_gate=True)
    args = parser.parse_args(["mission", "--target-gate"])
    assert config(args).perception == PerceptionConfig(target_gate=True)
    args = parser.parse_args(["benchmark", "--water", "pool", "--water-restoration"])
    assert config(args).perception == PerceptionConfig(water="pool", water_restoration=True)
    args = parser.parse_args(["detector", "--water-restoration", "--levels", "pool"])
    assert args.water_restoration and args.levels == ("pool",)
    with pytest.raises(SystemExit):
        parser.parse_args(["benchmark", "--water", "muddy"])
    with pytest.raises(SystemExit):
        parser.parse_args(["detector", "--levels", "clear,clear"])
    assert dataclasses.replace(PerceptionConfig(), water="pool").water_level is WATER_LEVELS["pool"]
