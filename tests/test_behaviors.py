"""Behaviors (Tables I-II): critics at their thresholds, activations, per-DOF learners, files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from standin import StandinConfig, TargetFollowing1D, proportional_policy, run_policy

from odin_mj.behavior.behaviors import (
    ObstacleAvoidanceBehavior,
    TargetFollowingBehavior,
    obstacle_avoidance_activation,
    obstacle_avoidance_reward,
    obstacle_avoidance_rewards,
    target_following_activation,
    target_following_reward,
    target_following_rewards,
)
from odin_mj.behavior.coordination import BehaviorResponse
from odin_mj.learning.checkpoint import WeightsError
from odin_mj.learning.config import NQLConfig

EPS = 1e-9

# (|x_t| in m, Table II reward): "> 2 -> -1, > 0.5 -> 0, else +1", strict comparisons.
TF_CASES = [
    (0.0, 1.0),
    (0.5 - EPS, 1.0),
    (0.5, 1.0),
    (0.5 + EPS, 0.0),
    (1.0, 0.0),
    (2.0 - EPS, 0.0),
    (2.0, 0.0),
    (2.0 + EPS, -1.0),
    (3.0, -1.0),
]
# (|x_o| in m, Table I reward): "> 3.2 -> +1, > 1.6 -> 0, else -1", strict comparisons.
OA_CASES = [
    (0.0, -1.0),
    (1.6 - EPS, -1.0),
    (1.6, -1.0),
    (1.6 + EPS, 0.0),
    (2.5, 0.0),
    (3.2 - EPS, 0.0),
    (3.2, 0.0),
    (3.2 + EPS, 1.0),
    (4.0, 1.0),
]


@pytest.mark.parametrize(("dist", "reward"), TF_CASES)
def test_target_following_critic_matches_table_ii(dist: float, reward: float) -> None:
    assert target_following_reward(dist) == reward
    assert target_following_reward(-dist) == reward
    np.testing.assert_array_equal(target_following_rewards(np.array([dist, -dist])), reward)


@pytest.mark.parametrize(("dist", "reward"), OA_CASES)
def test_obstacle_avoidance_critic_matches_table_i(dist: float, reward: float) -> None:
    assert obstacle_avoidance_reward(dist) == reward
    assert obstacle_avoidance_reward(-dist) == reward
    np.testing.assert_array_equal(obstacle_avoidance_rewards(np.array([dist, -dist])), reward)


def test_target_following_activation_is_visibility() -> None:
    assert target_following_activation(True) == 1.0
    assert target_following_activation(False) == 0.0


@pytest.mark.parametrize(
    ("dist", "proximity", "table"),
    [
        (0.0, 1.0, 0.0),
        (1.0, 1.0, 1 / 3),
        (2.5, 0.5, 2.5 / 3),
        (3.0, 1 / 3, 1.0),
        (4.0, 0.0, 1.0),
        (5.0, 0.0, 1.0),
    ],
)
def test_obstacle_activation_rules(dist: float, proximity: float, table: float) -> None:
    assert obstacle_avoidance_activation(dist) == pytest.approx(proximity)
    assert obstacle_avoidance_activation(dist, rule="table") == pytest.approx(table)


def test_target_following_response_is_normalised_and_held_dofs_stay_zero() -> None:
    full = TargetFollowingBehavior(seed=0)
    r = full.respond_state([2.5, -2.5, 2.5], [0.3, -0.3, 0.3], activation=1.0, explore=True)
    assert isinstance(r, BehaviorResponse)
    assert np.linalg.norm(r.velocity) <= 1.0 + 1e-12 and r.activation == 1.0
    x_only = TargetFollowingBehavior(seed=0, dofs=(0,))
    for _ in range(20):
        r = x_only.respond_state([1.0, 1.0, 1.0], [0.0, 0.0, 0.0], activation=1.0, explore=True)
        assert r.velocity[1] == 0.0 and r.velocity[2] == 0.0
    td = x_only.learn_state([1, 1, 1], [0, 0, 0], [0.3, 0.5, 0.5], [0.9, 1, 1], [0, 0, 0])
    assert np.isfinite(td[0]) and np.isnan(td[1:]).all()


def test_target_following_learns_off_policy_from_applied_action() -> None:
    """Watching a PD controller drive the stand-in, the x learner learns to act like it: its
    greedy action then pushes toward the desired distance and tracks the target.

    The net here is 16-16: with the paper's 3-4-2-1 the same data gives a good greedy policy
    for only 2 of 5 seeds (the others collapse to one action; runs/standin_ablation/ shows the
    same limit when learning on-line), which would make this a test of luck, not of the
    off-policy plumbing."""
    cfg = NQLConfig.sonql(hidden=(16, 16))
    behavior = TargetFollowingBehavior(cfg, seed=1, dofs=(0,))
    env = TargetFollowing1D(StandinConfig(), seed=2)
    rng = np.random.default_rng(3)
    obs = env.reset()
    for _ in range(1500):
        # The applied command is the controller's (half the time random), never the behavior's.
        a = proportional_policy(obs) if rng.random() > 0.5 else float(rng.uniform(-1, 1))
        nxt, _, lost = env.step(a)
        behavior.learn_state(
            [obs[0], 0, 0], [obs[1], 0, 0], [a, 0, 0], [nxt[0], 0, 0], [nxt[1], 0, 0]
        )
        obs = env.next_observation(nxt, lost)
    learner = behavior.learners[0]
    for e in (-2.0, -1.0, 1.0, 2.0):
        assert np.sign(learner.greedy([e, 0.0])) == np.sign(e)
    assert run_policy(learner.greedy, StandinConfig(), seed=9, episodes=1)[0] > 900


def test_obstacle_avoidance_response_and_learning_shapes() -> None:
    behavior = ObstacleAvoidanceBehavior(seed=0)
    r = behavior.respond_state([1.0, 4.0, -2.0], activation=obstacle_avoidance_activation(1.0))
    assert r.activation == 1.0 and np.linalg.norm(r.velocity) <= 1.0 + 1e-12
    td = behavior.learn_state([1.0, 4.0, -2.0], r.velocity, [1.2, 4.0, -2.0])
    assert td.shape == (3,) and np.isfinite(td).all()


def test_behavior_checkpoint_round_trip(tmp_path: Path) -> None:
    behavior = TargetFollowingBehavior(NQLConfig.sonql(), seed=4)
    for k in range(30):
        e = np.array([np.sin(k), np.cos(k), 0.5])
        behavior.learn_state(e, 0.1 * e, 0.2 * e, 0.9 * e, 0.1 * e)
    path = tmp_path / "tf.nql"
    behavior.save(path, metadata={"reward": 955.0})
    loaded, meta = TargetFollowingBehavior.load(path, expected_config=NQLConfig.sonql())
    assert meta == {"reward": 955.0} and loaded.dofs == (0, 1, 2) and loaded.seed == 4
    for d in range(3):
        for a, b in zip(behavior.learners[d].weights(), loaded.learners[d].weights(), strict=True):
            np.testing.assert_array_equal(a, b)
    e, v = np.array([1.0, -1.0, 0.5]), np.zeros(3)
    np.testing.assert_array_equal(
        behavior.respond_state(e, v, 1.0, explore=True).velocity,
        loaded.respond_state(e, v, 1.0, explore=True).velocity,
    )


def test_behavior_load_errors(tmp_path: Path) -> None:
    path = tmp_path / "oa.nql"
    ObstacleAvoidanceBehavior(seed=0).save(path)
    with pytest.raises(WeightsError, match="not 'target_following'"):
        TargetFollowingBehavior.load(path)
    with pytest.raises(WeightsError, match="config differs"):
        ObstacleAvoidanceBehavior.load(path, expected_config=NQLConfig.sonql("obstacle_avoidance"))
    path.write_bytes(path.read_bytes()[:-10])
    with pytest.raises(WeightsError, match="oa.nql"):
        ObstacleAvoidanceBehavior.load(path)
    with pytest.raises(WeightsError, match="not found"):
        ObstacleAvoidanceBehavior.load(tmp_path / "none.nql")


def test_standin_is_deterministic_and_in_table_ranges() -> None:
    cfg = StandinConfig(episode_length=300)
    a, b = TargetFollowing1D(cfg, seed=5), TargetFollowing1D(cfg, seed=5)
    rng = np.random.default_rng(0)
    for _ in range(300):
        u = float(rng.uniform(-1, 1))
        (oa, ra, _), (ob, rb, _) = a.step(u), b.step(u)
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb and abs(oa[0]) <= 3.0 and abs(oa[1]) <= 0.3
        assert abs(a.target_velocity) <= 0.2


def test_standin_vehicle_lag_is_first_order() -> None:
    env = TargetFollowing1D(StandinConfig(lag_tau=1.5), seed=0)
    env.step(1.0)
    assert env.vehicle_velocity == pytest.approx((1.0 - np.exp(-1.0 / 1.5)) / 3.0)


def test_proportional_policy_reference_scores_high_with_exploration() -> None:
    totals = run_policy(proportional_policy, StandinConfig(), seed=0, episodes=2)
    assert min(totals) > 900


def test_standin_lost_transition_is_learnt_as_it_happened_then_reset() -> None:
    env = TargetFollowing1D(StandinConfig(on_lost="reset"), seed=0)
    env.target_velocity, env._segment_left = 0.2, 1e9
    lost, obs, reward = False, None, None
    for _ in range(100):  # the vehicle backs away at full speed until the target is lost
        obs, reward, lost = env.step(-1.0)
        if lost:
            break
    assert lost and obs[0] == 3.0 and reward == -1.0
    np.testing.assert_array_equal(env.next_observation(obs, lost), [0.0, env.observation()[1]])
    clamp = TargetFollowing1D(StandinConfig(on_lost="clamp"), seed=0)
    clamp.target_velocity, clamp._segment_left = 0.2, 1e9
    for _ in range(100):
        clamp.step(-1.0)
    assert clamp.error == 3.0


def test_own_velocity_input_is_a_third_state_input_and_is_required() -> None:
    """A 3-input learner (``TrainConfig.own_velocity_input``) reads the vehicle's own velocity:
    leaving it out is an error, and the response depends on it."""
    cfg = NQLConfig.sonql(input_range=(3.0, 0.3, 1 / 3), hidden=(8, 8))
    behavior = TargetFollowingBehavior(cfg, seed=0, dofs=(0,))
    assert behavior.uses_own_velocity and behavior.learners[0].n_state == 3
    e, v = np.array([1.0, 0.0, 0.0]), np.zeros(3)
    with pytest.raises(ValueError, match="own_velocity"):
        behavior.respond_state(e, v, 1.0)
    q_slow = behavior.learners[0].q_values([1.0, 0.0, 0.0])
    q_fast = behavior.learners[0].q_values([1.0, 0.0, 0.3])
    assert not np.allclose(q_slow, q_fast)
    td = behavior.learn_state(e, v, [0.5, 0, 0], e, v, None, [0.0, 0, 0], [0.1, 0, 0])
    assert np.isfinite(td[0]) and np.isnan(td[1:]).all()
    with pytest.raises(ValueError, match="own_velocity"):
        behavior.learn_state(e, v, [0.5, 0, 0], e, v)
    # Table II's two inputs ignore it; other sizes are refused.
    two = TargetFollowingBehavior(NQLConfig.sonql(), seed=0, dofs=(0,))
    assert not two.uses_own_velocity
    np.testing.assert_array_equal(
        two.respond_state(e, v, 1.0).velocity,
        two.respond_state(e, v, 1.0, own_velocity=[0.3, 0, 0]).velocity,
    )
    with pytest.raises(ValueError, match="2 or 3 state inputs"):
        TargetFollowingBehavior(NQLConfig.sonql(input_range=(3.0,)), seed=0)


def test_weights_saved_without_replay_act_the_same_and_start_an_empty_database(
    tmp_path: Path,
) -> None:
    behavior = TargetFollowingBehavior(NQLConfig.sonql(), seed=4, dofs=(0,))
    for k in range(40):
        e = np.array([np.sin(k), 0.0, 0.0])
        behavior.learn_state(e, 0.1 * e, 0.2 * e, 0.9 * e, 0.1 * e)
    full, small = tmp_path / "full.ckpt", tmp_path / "small.ckpt"
    behavior.save(full)
    behavior.save(small, {"shipped": True}, include_replay=False)
    assert small.stat().st_size < full.stat().st_size / 5
    loaded, meta = TargetFollowingBehavior.load(small)
    assert meta == {"shipped": True}
    assert loaded.learners[0].replay.count == 0
    assert TargetFollowingBehavior.load(full)[0].learners[0].replay.count == 40
    for x in np.linspace(-3, 3, 7):
        state = [x, 0.05]
        assert loaded.learners[0].greedy(state) == behavior.learners[0].greedy(state)
