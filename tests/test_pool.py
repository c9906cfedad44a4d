"""The pool's size and the behavior period, each defined once: the pool read from the MJCF
(odin_mj.sim.pool), the period in odin_mj.sim.params; what is derived from them keeps today's
numbers."""

import numpy as np

from odin_mj.behavior.reacquire import ReacquireConfig
from odin_mj.perception.pipeline import Perception
from odin_mj.sim.params import BEHAVIOR_PERIOD_S
from odin_mj.sim.physics import OdinPhysics
from odin_mj.sim.pool import POOL_INTERIOR_BOUNDS, interior_bounds
from odin_mj.tasks import paths
from odin_mj.tasks.avoid import AVOID_START_HIGH, AVOID_START_LOW
from odin_mj.tasks.mission import MissionConfig


def test_the_pool_bounds_come_from_the_model_and_equal_the_pools_size():
    # models/pool.xml: walls' inner faces at x = +-8 m, y = +-10 m, the floor at z = -8 m and
    # the surface at z = 0, read from the geoms' positions and sizes, bit for bit.
    assert POOL_INTERIOR_BOUNDS == ((-8.0, 8.0), (-10.0, 10.0), (-8.0, 0.0))
    assert paths.POOL_INTERIOR_BOUNDS is POOL_INTERIOR_BOUNDS  # the paths' default bounds
    physics = OdinPhysics.from_pool()
    assert interior_bounds(physics.model.ptr, physics.data.ptr) == POOL_INTERIOR_BOUNDS
    wall = physics.model.name2id("wall_right", "geom")
    physics.model.geom_pos[wall, 0] -= 1.0  # a narrower pool is read as it is
    assert interior_bounds(physics.model.ptr, physics.data.ptr)[0] == (-8.0, 7.0)


def test_obstacle_avoidance_starts_keep_todays_box():
    np.testing.assert_array_equal(AVOID_START_LOW, [-7.3, -9.3, -7.3])
    np.testing.assert_array_equal(AVOID_START_HIGH, [7.3, 9.3, -0.7])


def test_the_behavior_period_is_defined_once():
    assert BEHAVIOR_PERIOD_S == 1.0  # section V's sample time
    assert MissionConfig().period_s == BEHAVIOR_PERIOD_S
    assert ReacquireConfig().period_s == BEHAVIOR_PERIOD_S
    assert Perception.sense.__defaults__ == (BEHAVIOR_PERIOD_S,)
