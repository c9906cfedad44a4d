"""The pool's size, read from the MJCF: the one place its dimensions come from.

models/pool.xml builds the pool from a floor plane and four box walls; the interior is the box
they close, up to the water surface (world z = 0). ``interior_box`` reads it from any compiled
model (an edited one too, e.g. a smaller pool in a test); ``POOL_INTERIOR_BOUNDS`` is that box
of the shipped scene, read once at import (compiling the scene takes ~10 ms). Code that needs
the pool's extent (the paths' bounds, the soak's and obstacle-avoidance training's start
boxes, the mission's clearances and figures) takes it from here rather than spelling 8 m or
10 m.
"""

from __future__ import annotations

import mujoco
import numpy as np

from odin_mj.sim import names

__all__ = ["POOL_INTERIOR_BOUNDS", "WATER_SURFACE_Z", "interior_box", "interior_bounds"]

#: Height of the water surface in the world frame (m): models/pool.xml's `water_surface`, the
#: frame's definition (the interior's top).
WATER_SURFACE_Z = 0.0


def interior_box(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) corners of the pool's interior (world frame, m): the walls' inner faces, the
    floor's plane and the water surface. The geoms' poses are those of ``data`` after a
    kinematics pass (run here), so an edited model is read as it is."""
    mujoco.mj_kinematics(model, data)
    low = np.full(3, -np.inf)
    high = np.full(3, np.inf)
    high[2] = WATER_SURFACE_Z
    for geom in names.POOL_GEOMS:
        g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, geom)
        if g < 0:
            raise ValueError(f"pool geom {geom!r} missing from the model")
        centre = data.geom_xpos[g]
        rot = data.geom_xmat[g].reshape(3, 3)
        if not np.allclose(np.abs(rot), np.eye(3), atol=1e-6):
            raise ValueError(f"pool geom {geom!r} is not axis-aligned")
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
            if rot[2, 2] < 0:
                raise ValueError(f"pool plane {geom!r} faces down")
            low[2] = max(low[2], centre[2])  # the floor: a plane facing up
            continue
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX:
            raise ValueError(f"pool geom {geom!r} is neither a plane nor a box")
        half = model.geom_size[g]
        axis = int(np.argmin(half))  # a wall's thin axis
        if centre[axis] > 0:
            high[axis] = min(high[axis], centre[axis] - half[axis])
        else:
            low[axis] = max(low[axis], centre[axis] + half[axis])
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(low < high)):
        raise ValueError(f"the pool geoms do not close a box: low {low}, high {high}")
    return low, high


def interior_bounds(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[tuple[float, float], ...]:
    """``interior_box`` as ((x_min, x_max), (y_min, y_max), (z_min, z_max)), Python floats
    (``TargetPath``'s bounds format)."""
    low, high = interior_box(model, data)
    return tuple((float(lo), float(hi)) for lo, hi in zip(low, high, strict=True))


def _shipped_bounds() -> tuple[tuple[float, float], ...]:
    model = mujoco.MjModel.from_xml_path(str(names.POOL_XML))
    return interior_bounds(model, mujoco.MjData(model))


#: The shipped pool's interior, world frame, m: ((x_min, x_max), (y_min, y_max), (z_min, z_max)),
#: ((-8, 8), (-10, 10), (-8, 0)) for models/pool.xml (tests/test_pool.py).
POOL_INTERIOR_BOUNDS: tuple[tuple[float, float], ...] = _shipped_bounds()
