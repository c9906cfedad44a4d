"""`odin-mj detector-range`: the camera detector's recall, false positives and range error
against the target's range, at each water level (docs/water.md, issue 28 item 3).

The vehicle stands at one pose in the pool (``VEHICLE_POSITION_WORLD``, heading world +y, the
`neutral` attitude); the target is placed at each range r (from the camera's optical centre)
once on the camera's axis and ``samples - 1`` times off it, its centre at a pixel drawn
uniformly where the whole disc lies inside the image and the sphere inside the pool (seeded:
the same placements at every level). Each frame is the mission's (``Perception.render`` with
``PerceptionConfig(water=level)``) and goes through the mission's detector. A detection whose
centroid lies within ``gate_px`` pixels, or the target's apparent radius if larger, of the
true centre's projection is the target (a hit: recall, range error); any other detection is a
false positive. ``absent`` more frames per level, from random poses in the pool with the target
hidden under the floor, count the false positives with no target in view.

Writes DIR/detector_range.json (the recipe, each level's parameters, per range and level:
recall, false-positive rate, median and 90th-percentile range error; the range where recall
first falls below 0.5; the range out to which recall stays >= 0.95; provenance) and
DIR/detector_range.png.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import mujoco
import numpy as np
from tqdm import tqdm

from odin_mj.apps.outputs import atomic_savefig, atomic_write_json, prepare_output_dir
from odin_mj.apps.provenance import provenance
from odin_mj.perception.camera import FOLLOW_DISTANCE_M
from odin_mj.perception.pipeline import Perception, PerceptionConfig
from odin_mj.perception.water import WATER_LEVELS, water_level
from odin_mj.sim import names
from odin_mj.sim.physics import OdinPhysics

__all__ = ["RangeRecipe", "detector_range", "run_detector_range"]

#: Where the vehicle stands (hull centre, world frame, m): mid-width and mid-depth, 1 m from
#: the back wall, so that 15 m ahead stays 3 m short of the front wall.
VEHICLE_POSITION_WORLD = (0.0, -9.0, -4.0)
#: Pool interior (world frame, m: x, y, z low and high; models/pool.xml).
POOL_LOW, POOL_HIGH = np.array([-8.0, -10.0, -8.0]), np.array([8.0, 10.0, 0.0])
#: The target sphere is kept this far (m) from every face of the pool, beyond its radius.
FACE_MARGIN_M = 0.05
#: The range out to which recall must stay >= 0.95 at the lightest level (follow distance + 3).
RECALL_RANGE_M = FOLLOW_DISTANCE_M + 3.0


@dataclass(frozen=True)
class RangeRecipe:
    """The curve's recipe (docs/water.md declares the one reported)."""

    ranges_m: tuple[float, ...] = tuple(float(r) for r in range(1, 16))  #: target ranges, m
    samples: int = 100  #: frames per range and level: 1 on the axis, the rest off it
    absent: int = 100  #: frames per level with the target hidden
    seed: int = 2026  #: the placements' seed
    levels: tuple[str, ...] = tuple(WATER_LEVELS)  #: water levels, lightest first
    gate_px: float = 3.0  #: a detection this near the true projection (or the radius) is a hit
    #: the detector undoes the water's colour cast (``PerceptionConfig.water_restoration``)
    restoration: bool = False

    def __post_init__(self) -> None:
        ranges = tuple(self.ranges_m)
        if not ranges or not all(isinstance(r, (int, float)) and 1.0 <= r <= 15.0 for r in ranges):
            raise ValueError(f"ranges_m must be values in [1, 15] m, got {self.ranges_m}")
        object.__setattr__(self, "ranges_m", tuple(float(r) for r in ranges))
        for name in ("samples", "absent", "seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
        if self.samples < 1:
            raise ValueError(f"samples must be >= 1, got {self.samples}")
        if not self.levels:
            raise ValueError("levels must name at least one water level")
        for level in self.levels:
            water_level(level)
        if not isinstance(self.restoration, bool):
            raise ValueError(f"restoration must be a bool, got {self.restoration!r}")
        if not 0.0 < self.gate_px < math.inf:
            raise ValueError(f"gate_px must be finite and > 0, got {self.gate_px}")


def _camera_pose(physics: OdinPhysics) -> tuple[np.ndarray, np.ndarray, int]:
    m = physics.model.ptr
    cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, names.FRONT_CAMERA)
    return physics.data.ptr.cam_xpos[cam].copy(), physics.data.ptr.cam_xmat[cam].reshape(3, 3), cam


def _set_vehicle(physics: OdinPhysics, position: np.ndarray, yaw: float, pitch: float) -> None:
    """Hull centre at `position` (world, m), heading `yaw` from world +x, nose up `pitch`."""
    d = physics.data.ptr
    qz = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    qy = np.array([math.cos(-pitch / 2), 0.0, math.sin(-pitch / 2), 0.0])  # body y is left
    q = np.empty(4)
    mujoco.mju_mulQuat(q, qz, qy)
    d.qpos[:3], d.qpos[3:7] = position, q
    physics.forward()


def _inside_pool(centre: np.ndarray, radius: float) -> bool:
    margin = radius + FACE_MARGIN_M
    return bool(np.all(centre >= POOL_LOW + margin) and np.all(centre <= POOL_HIGH - margin))


def placements(recipe: RangeRecipe, physics: OdinPhysics, width: int, height: int) -> dict:
    """Every frame's target centre (world, m) and its true pixel (u, v), per range; seeded."""
    rng = np.random.default_rng(recipe.seed)
    _set_vehicle(physics, np.array(VEHICLE_POSITION_WORLD), math.pi / 2, 0.0)
    origin, xmat, cam = _camera_pose(physics)
    m = physics.model.ptr
    radius = float(
        m.geom_size[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, names.TARGET_GEOM), 0]
    )
    f = (height / 2.0) / math.tan(math.radians(float(m.cam_fovy[cam])) / 2.0)
    out = {}
    for r in recipe.ranges_m:
        # The disc's radius on the axis, widened by a quarter for the corners' ellipses.
        margin = 1.25 * f * math.tan(math.asin(radius / r)) + 1.0
        if 2 * margin >= min(width, height):
            raise ValueError(f"the target at {r} m does not fit in a {width}x{height} image")

        def centre(u: float, v: float, r: float = r) -> np.ndarray:
            # MuJoCo's camera frame: x right, y up, looking along -z.
            ray = xmat @ np.array([(u - width / 2) / f, -(v - height / 2) / f, -1.0])
            return origin + r * ray / np.linalg.norm(ray)

        frames = [(centre(width / 2.0, height / 2.0), (width / 2.0, height / 2.0))]
        for _ in range(100_000):
            if len(frames) == recipe.samples:
                break
            u, v = rng.uniform(margin, width - margin), rng.uniform(margin, height - margin)
            if _inside_pool(centre(u, v), radius):
                frames.append((centre(u, v), (u, v)))
        if len(frames) < recipe.samples:
            raise ValueError(f"no room in the pool for {recipe.samples} placements at {r} m")
        out[r] = frames
    poses = [
        (rng.uniform(POOL_LOW + 1.0, POOL_HIGH - 1.0), rng.uniform(-math.pi, math.pi),
         rng.uniform(-0.35, 0.35))
        for _ in range(recipe.absent)
    ]  # fmt: skip
    return {"targets": out, "absent_poses": poses}


def _level_curve(
    recipe: RangeRecipe, level: str, physics: OdinPhysics, where: dict, bar: tqdm | None
) -> dict:
    perception = Perception(
        physics, PerceptionConfig(water=level, water_restoration=recipe.restoration)
    )
    bins = []
    try:
        _set_vehicle(physics, np.array(VEHICLE_POSITION_WORLD), math.pi / 2, 0.0)
        for r in recipe.ranges_m:
            hits, false, errors = 0, 0, []
            for centre, (u, v) in where["targets"][r]:
                physics.set_target_position_world(centre)
                physics.forward()
                det = perception.detector.detect(perception.render())
                if bar is not None:
                    bar.update()
                if det is None:
                    continue
                du, dv = det.centroid_px[0] - u, det.centroid_px[1] - v
                if math.hypot(du, dv) <= max(recipe.gate_px, det.radius_px):
                    hits += 1
                    errors.append(abs(det.range_m - r))
                else:
                    false += 1
            n = len(where["targets"][r])
            bins.append(
                {
                    "range_m": r,
                    "frames": n,
                    "recall": hits / n,
                    "false_positive_rate": false / n,
                    "range_error_median_m": float(np.median(errors)) if errors else None,
                    "range_error_p90_m": float(np.percentile(errors, 90)) if errors else None,
                }
            )
        hidden = np.array([0.0, 0.0, -50.0])  # under the floor: out of every view
        absent_false = 0
        for position, yaw, pitch in where["absent_poses"]:
            _set_vehicle(physics, position, yaw, pitch)
            physics.set_target_position_world(hidden)
            physics.forward()
            absent_false += perception.detector.detect(perception.render()) is not None
            if bar is not None:
                bar.update()
    finally:
        perception.close()
    below = [b["range_m"] for b in bins if b["recall"] < 0.5]
    held = 0.0
    for b in bins:
        if b["recall"] < 0.95:
            break
        held = b["range_m"]
    return {
        "water": WATER_LEVELS[level].to_dict(),
        "bins": bins,
        "absent_frames": recipe.absent,
        "absent_false_positive_rate": absent_false / recipe.absent if recipe.absent else None,
        "recall_below_half_from_m": below[0] if below else None,
        "recall_at_least_095_to_m": held,
    }


def detector_range(recipe: RangeRecipe = RangeRecipe(), progress: bool = False) -> dict:
    """The curves of ``recipe`` (module docstring), one entry per level, in its order."""
    config = PerceptionConfig()
    physics = OdinPhysics.from_pool()
    where = placements(recipe, physics, config.camera_width, config.camera_height)
    total = len(recipe.levels) * (sum(len(v) for v in where["targets"].values()) + recipe.absent)
    bar = tqdm(total=total, desc="detector-range", unit="frame") if progress else None
    try:
        levels = {
            level: _level_curve(recipe, level, physics, where, bar) for level in recipe.levels
        }
    finally:
        if bar is not None:
            bar.close()
    return {"recipe": asdict(recipe), "levels": levels}


def plot_detector_range(result: dict, path: str | Path) -> Path:
    """Recall, false-positive rate and range error against range, one line per level."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    for level, curve in result["levels"].items():
        r = [b["range_m"] for b in curve["bins"]]
        (line,) = axes[0].plot(r, [b["recall"] for b in curve["bins"]], "o-", label=level)
        axes[1].plot(
            r, [b["false_positive_rate"] for b in curve["bins"]], "o-", color=line.get_color()
        )
        med = [
            np.nan if b["range_error_median_m"] is None else b["range_error_median_m"]
            for b in curve["bins"]
        ]
        p90 = [
            np.nan if b["range_error_p90_m"] is None else b["range_error_p90_m"]
            for b in curve["bins"]
        ]
        axes[2].plot(r, med, "o-", color=line.get_color(), label=f"{level} median")
        axes[2].plot(r, p90, "--", color=line.get_color(), label=f"{level} 90 %")
    for ax, title in zip(
        axes, ("recall", "false-positive rate", "range error |r_det - r| (m)"), strict=True
    ):
        ax.axvline(RECALL_RANGE_M, color="grey", lw=0.8, ls=":")
        ax.set_xlabel("target range from the camera (m)")
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[0].axhline(0.95, color="grey", lw=0.8)
    axes[0].axhline(0.5, color="grey", lw=0.8, ls="--")
    axes[0].set_ylim(-0.03, 1.03)
    axes[0].legend(title="water", fontsize=8)
    axes[2].set_yscale("log")
    axes[2].legend(fontsize=6, ncol=2)
    fig.suptitle(
        f"Detector against range and water (dotted: follow distance + 3 m = {RECALL_RANGE_M:g} m)"
    )
    fig.tight_layout()
    try:
        return atomic_savefig(fig, path, dpi=110)
    finally:
        plt.close(fig)


def run_detector_range(
    out: str | Path, recipe: RangeRecipe = RangeRecipe(), progress: bool = True
) -> dict:
    """Run ``detector_range`` and write DIR/detector_range.json and .png (module docstring)."""
    out = prepare_output_dir(out)
    start = time.perf_counter()
    result = detector_range(recipe, progress)
    result["wall_time_s"] = time.perf_counter() - start
    result["recall_range_m"] = RECALL_RANGE_M
    result["provenance"] = provenance(seed=recipe.seed)
    plot_detector_range(result, out / "detector_range.png")
    atomic_write_json(out / "detector_range.json", result, indent=1)
    return result
