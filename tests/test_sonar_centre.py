"""Table I sonar codification on hand-computed scenes (no MuJoCo).

Layout used here (body frame: x forward, y left, z up): front +x, back -x, left +y, right -y,
up +z, down -z, front-left and front-right at +-45 deg in the horizontal plane; each transducer
sits on the 0.3 m hull along its own beam. A wall at body x = a hit by a 45-degree beam is at
range a * sqrt(2) - 0.3 and at the point (a, +-a, 0).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from odin_mj.perception.sonar import OBSTACLE_RANGE_M, ObstacleState, SonarNoise, obstacle_state

C = math.sqrt(0.5)
DIRECTIONS = np.array(
    [
        [1.0, 0.0, 0.0],  # 0 front
        [-1.0, 0.0, 0.0],  # 1 back
        [0.0, 1.0, 0.0],  # 2 left
        [0.0, -1.0, 0.0],  # 3 right
        [0.0, 0.0, 1.0],  # 4 up
        [0.0, 0.0, -1.0],  # 5 down
        [C, C, 0.0],  # 6 front-left
        [C, -C, 0.0],  # 7 front-right
    ]
)
ORIGINS = 0.3 * DIRECTIONS
INF = np.inf
DIAG_TO_WALL_AT_2_3 = 2.3 * math.sqrt(2.0) - 0.3  # 2.9527 m


def _scan(**beams: float) -> np.ndarray:
    names = ["front", "back", "left", "right", "up", "down", "front_left", "front_right"]
    ranges = np.full(8, INF)
    for name, value in beams.items():
        ranges[names.index(name)] = value
    return ranges


def _state(ranges: np.ndarray, **kwargs: object) -> ObstacleState:
    return obstacle_state(ranges, ORIGINS, DIRECTIONS, **kwargs)


def test_wall_in_front() -> None:
    # Wall plane x = 2.3: front hits (2.3, 0, 0); the diagonals hit (2.3, +-2.3, 0).
    ranges = _scan(front=2.0, front_left=DIAG_TO_WALL_AT_2_3, front_right=DIAG_TO_WALL_AT_2_3)
    s = _state(ranges)
    # x: the front beam's point, 2.3. The 45-degree beams count toward no axis (they only feed
    # the activation), so y and z have nothing along them -> +4.
    np.testing.assert_allclose(s.centre, [2.3, 4.0, 4.0])
    np.testing.assert_allclose(s.axis_distance, [2.3, 4.0, 4.0])
    assert s.nearest_m == pytest.approx(2.3)
    assert s.activation == pytest.approx((4.0 - 2.3) / 3.0)  # 0.5667
    assert s.n_returns == 3


def test_wall_in_front_plain_per_axis_mean_leaves_y_free() -> None:
    ranges = _scan(front=2.0, front_left=DIAG_TO_WALL_AT_2_3, front_right=DIAG_TO_WALL_AT_2_3)
    s = _state(ranges, per_side=False)
    np.testing.assert_allclose(s.centre, [2.3, 4.0, 4.0], atol=1e-12)


def test_side_wall_seen_by_a_diagonal_beam_is_no_obstacle_ahead() -> None:
    # Wall y = 2.3 on the left: left beam -> (0, 2.3, 0); front-left -> (2.3, 2.3, 0).
    s = _state(_scan(left=2.0, front_left=DIAG_TO_WALL_AT_2_3))
    np.testing.assert_allclose(s.centre, [4.0, 2.3, 4.0])
    assert s.nearest_m == pytest.approx(2.3)


def test_corner_front_and_right() -> None:
    # Walls x = 2.3 and y = -1.8. front -> (2.3, 0, 0); right (range 1.5) -> (0, -1.8, 0);
    # front-right reaches y = -1.8 first (range 1.8 sqrt 2 - 0.3 = 2.2456) -> (1.8, -1.8, 0);
    # front-left -> (2.3, 2.3, 0).
    ranges = _scan(
        front=2.0, right=1.5, front_right=1.8 * math.sqrt(2.0) - 0.3, front_left=DIAG_TO_WALL_AT_2_3
    )
    s = _state(ranges)
    # x: the front beam, 2.3; y: the right beam, -1.8 (the diagonals count toward no axis).
    np.testing.assert_allclose(s.centre, [2.3, -1.8, 4.0])
    assert s.nearest_m == pytest.approx(1.8)
    assert s.activation == pytest.approx((4.0 - 1.8) / 3.0)  # 0.7333
    assert s.n_returns == 4


def test_floor_below() -> None:
    s = _state(_scan(down=2.2))  # floor at z = -2.5
    np.testing.assert_allclose(s.centre, [4.0, 4.0, -2.5])
    assert s.nearest_m == pytest.approx(2.5)
    assert s.activation == pytest.approx(0.5)


def test_very_close_obstacle_saturates_activation() -> None:
    s = _state(_scan(down=0.5))  # floor at z = -0.8: (4 - 0.8) / 3 > 1
    assert s.activation == 1.0
    np.testing.assert_allclose(s.centre, [4.0, 4.0, -0.8])


def test_no_returns_gives_zero_activation_and_far_centre() -> None:
    s = _state(_scan())
    np.testing.assert_array_equal(s.centre, [4.0, 4.0, 4.0])
    assert s.activation == 0.0 and s.nearest_m == INF and s.n_returns == 0


def test_returns_beyond_max_range_are_ignored() -> None:
    s = _state(_scan(front=4.5, left=3.9))  # left point at y = 4.2, clipped to 4
    assert s.n_returns == 1
    np.testing.assert_allclose(s.centre, [4.0, 4.0, 4.0])
    assert s.nearest_m == pytest.approx(4.2) and s.activation == 0.0
    assert OBSTACLE_RANGE_M == 4.0


def test_state_is_immutable() -> None:
    s = _state(_scan(front=1.0))
    with pytest.raises(ValueError):
        s.centre[0] = 0.0


@pytest.mark.parametrize(
    ("ranges", "origins", "directions"),
    [
        (np.full(7, INF), ORIGINS, DIRECTIONS),
        (np.full(8, INF), ORIGINS[:, :2], DIRECTIONS),
        (_scan(front=-1.0), ORIGINS, DIRECTIONS),
        (_scan(front=np.nan), ORIGINS, DIRECTIONS),
        (_scan(), ORIGINS, 2.0 * DIRECTIONS),
    ],
)
def test_bad_inputs_raise(ranges: np.ndarray, origins: np.ndarray, directions: np.ndarray) -> None:
    with pytest.raises(ValueError):
        obstacle_state(ranges, origins, directions)


def test_noise_is_deterministic_under_a_seed() -> None:
    ranges = _scan(front=2.0, right=1.5, down=3.0)
    a = SonarNoise(0.05, 0.2, np.random.default_rng(11))
    b = SonarNoise(0.05, 0.2, np.random.default_rng(11))
    runs_a = [a.apply(ranges) for _ in range(20)]
    runs_b = [b.apply(ranges) for _ in range(20)]
    np.testing.assert_array_equal(np.array(runs_a), np.array(runs_b))
    other = SonarNoise(0.05, 0.2, np.random.default_rng(12)).apply(ranges)
    assert not np.array_equal(other, runs_a[0])
    stacked = np.array(runs_a)
    assert np.all(np.isinf(stacked[:, 1]))  # no return stays no return
    assert np.any(np.isinf(stacked[:, 0]))  # some dropouts at p = 0.2 over 20 scans
    finite = stacked[np.isfinite(stacked[:, 0]), 0]
    assert np.all(np.abs(finite - 2.0) < 0.3)


def test_noise_off_is_identity_and_full_dropout_is_blind() -> None:
    ranges = _scan(front=2.0)
    rng = np.random.default_rng(0)
    np.testing.assert_array_equal(SonarNoise(0.0, 0.0, rng).apply(ranges), ranges)
    assert np.all(np.isinf(SonarNoise(0.0, 1.0, rng).apply(ranges)))
    with pytest.raises(ValueError):
        SonarNoise(-0.1, 0.0, rng)


# -- the "unexplained" rule for the 45-degree beams (docs/obstacles.md) ------------------------


def test_a_pillar_seen_by_a_diagonal_alone_enters_both_axes() -> None:
    s = _state(_scan(front_left=1.0), diagonals="unexplained")
    p = (0.3 + 1.0) * C  # the return's point, (p, p, 0)
    np.testing.assert_allclose(s.centre, [p, p, 4.0])
    right = _state(_scan(front_right=1.0), diagonals="unexplained")
    np.testing.assert_allclose(right.centre, [p, -p, 4.0])
    # As built, the same return moves the activation and no axis.
    np.testing.assert_allclose(_state(_scan(front_left=1.0)).centre, [4.0, 4.0, 4.0])
    assert s.activation == _state(_scan(front_left=1.0)).activation


@pytest.mark.parametrize("turn_deg", [-30.0, -10.0, 0.0, 10.0, 30.0])
def test_a_wall_met_by_a_diagonal_stays_the_wall_it_is(turn_deg: float) -> None:
    # A side wall 2.3 m to the left, turned by psi: its points n . q = 2.3, n = (sin, cos).
    psi = math.radians(turn_deg)
    n = np.array([math.sin(psi), math.cos(psi), 0.0])

    def hit(beam: int) -> float:
        return (2.3 - n @ ORIGINS[beam]) / (n @ DIRECTIONS[beam])

    s = _state(_scan(left=hit(2), front_left=hit(6)), diagonals="unexplained")
    as_built = _state(_scan(left=hit(2), front_left=hit(6)))
    np.testing.assert_array_equal(s.centre, as_built.centre)
    assert s.centre[0] == 4.0  # not an obstacle ahead
    # A front wall met by the front-right beam: the front beam explains it, no y.
    front = _state(_scan(front=2.0, front_right=DIAG_TO_WALL_AT_2_3), diagonals="unexplained")
    np.testing.assert_allclose(front.centre, [2.3, 4.0, 4.0])


def test_a_pillar_nearer_than_the_side_wall_enters_the_axis_ahead() -> None:
    # The left beam sees a wall 3.5 m away; the diagonal a pillar at 1 m: not one wall.
    s = _state(_scan(left=3.2, front_left=1.0), diagonals="unexplained")
    p = 1.3 * C
    np.testing.assert_allclose(s.centre, [p, p, 4.0])
    # The nearer of the axis's own return and the diagonal's is kept.
    t = _state(_scan(front=0.2, front_left=1.0), diagonals="unexplained")
    np.testing.assert_allclose(t.centre[0], 0.5)


def test_an_unknown_diagonal_rule_is_refused() -> None:
    with pytest.raises(ValueError, match="diagonals"):
        _state(_scan(front=1.0), diagonals="both")
