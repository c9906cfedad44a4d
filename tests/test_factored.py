"""One network per behavior (odin_mj.learning.factored): additive Q, its gradient, learning,
files, and the behavior and training wiring."""

from __future__ import annotations

import dataclasses
import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from odin_mj.behavior.behaviors import ObstacleAvoidanceBehavior, TargetFollowingBehavior
from odin_mj.learning.checkpoint import WeightsError
from odin_mj.learning.config import NQLConfig
from odin_mj.learning.factored import N_DOFS, FactoredQLearner, network_config
from odin_mj.learning.presets import learner_config


def _config(**overrides) -> NQLConfig:  # noqa: ANN003
    base = learner_config(
        "sonql-gap", "target_following", input_range=(3.0, 0.3, 0.375), network_per="behavior"
    )
    return dataclasses.replace(base, **overrides)


def _states(rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(-1, 1, (3, 3)) * np.array([3.0, 0.3, 0.375])


def test_greedy_joint_action_is_the_argmax_over_the_whole_joint_set() -> None:
    """The per-DOF argmax is the exact maximiser of the summed Q over all 21^3 joint actions,
    each joint action evaluated through the network itself (float64 path)."""
    cfg = _config(n_actions=7)  # 343 joint actions keep the brute force quick
    learner = FactoredQLearner.for_behavior(cfg, seed=3)
    rng = np.random.default_rng(0)
    for _ in range(5):
        s = _states(rng)
        joint = np.array(list(itertools.product(learner.actions, repeat=N_DOFS)))
        totals = np.zeros(len(joint))
        for d in range(N_DOFS):
            state_d = np.concatenate([s.reshape(-1), np.eye(N_DOFS)[d]])
            x = np.column_stack([np.tile(learner._scaled(state_d), (len(joint), 1)), joint[:, d]])
            totals += learner.net.output(learner.params, x)
        np.testing.assert_array_equal(learner.greedy_all(s), joint[int(np.argmax(totals))])


def test_update_is_a_gradient_step_on_the_summed_q() -> None:
    """Online SGD, no target network: the step equals -lr times the finite-difference gradient
    of 0.5 (sum_d Q(s, d, a_d) - y)^2 with the target y held (semi-gradient Q-learning)."""
    cfg = _config(
        optimizer="sgd",
        learning_rate=1e-3,
        replay_size=0,
        target_period=0,
        action_gap=0.0,
        hidden=(4, 2),
    )
    learner = FactoredQLearner.for_behavior(cfg, seed=1)
    rng = np.random.default_rng(1)
    s, s2, a, r = _states(rng), _states(rng), np.array([0.3, -0.6, 1.0]), 2.0
    full, full2 = learner._scaled_full(s), learner._scaled_full(s2)
    y = r + cfg.gamma * learner.q_all(learner._rows(full2[None])).max(axis=1).sum()
    inputs = np.column_stack([learner._rows(full[None]), a])

    def loss(flat: np.ndarray) -> float:
        params = learner.net.views(flat)
        return 0.5 * (learner.net.output(params, inputs).sum() - y) ** 2

    flat0 = learner._flat.copy()
    h = 1e-6
    grad = np.array(
        [(loss(flat0 + h * e) - loss(flat0 - h * e)) / (2 * h) for e in np.eye(len(flat0))]
    )
    td = learner.update_all(s, a, r, s2)
    assert td == pytest.approx(y - learner.net.output(learner.net.views(flat0), inputs).sum())
    np.testing.assert_allclose(learner._flat - flat0, -1e-3 * grad, rtol=1e-5, atol=1e-10)


def test_learns_a_three_dof_bandit_from_the_summed_reward() -> None:
    """gamma 0, reward = sum over DOFs of +1 if sign(a_d) == sign(s_d) else -1: from the sum
    alone the one network learns every DOF's sign (credit assignment across DOFs)."""
    cfg = dataclasses.replace(
        learner_config("sonql-wide", "obstacle_avoidance"), network_per="behavior", gamma=0.0
    )
    learner = FactoredQLearner.for_behavior(cfg, seed=0)
    rng = np.random.default_rng(2)
    for _ in range(1500):
        s = rng.uniform(-4, 4, (3, 1))
        a = learner.act_all(s, explore=True)
        r = float(np.sum(np.where(np.sign(a) == np.sign(s[:, 0]), 1.0, -1.0)))
        learner.update_all(s, a, r, rng.uniform(-4, 4, (3, 1)))
    test = rng.uniform(-4, 4, (200, 3, 1))
    test = test[np.abs(test).min(axis=(1, 2)) > 0.5]
    right = [np.mean(np.sign(learner.greedy_all(s)) == np.sign(s[:, 0])) for s in test]
    assert np.mean(right) > 0.95


def test_network_config_and_shape_checks() -> None:
    cfg = _config()
    net = network_config(cfg)
    assert net.input_range == (3.0, 0.3, 0.375) * 3 + (1.0, 1.0, 1.0)
    learner = FactoredQLearner.for_behavior(cfg, seed=0)
    assert learner.n_state == 12 and learner.n_full == 9
    with pytest.raises(ValueError, match="states must hold 3 x 3"):
        learner.greedy_all(np.zeros(8))
    with pytest.raises(ValueError, match="actions must be 3"):
        learner.update_all(np.zeros(9), [0.0, 0.0], 0.0, np.zeros(9))
    with pytest.raises(ValueError, match="network_per"):
        NQLConfig(network_per="dofs")


def test_behavior_with_one_network_saves_loads_and_resumes_bitwise(tmp_path: Path) -> None:
    cfg = _config(replay_size=200)
    behavior = TargetFollowingBehavior(cfg, seed=5)
    assert behavior.network is not None and behavior.learners == {}
    rng = np.random.default_rng(3)

    def transitions(b: TargetFollowingBehavior, n: int) -> None:
        local = np.random.default_rng(9)
        for _ in range(n):
            e, v, u = (
                local.uniform(-3, 3, 3),
                local.uniform(-0.3, 0.3, 3),
                local.uniform(-0.3, 0.3, 3),
            )
            resp = b.respond_state(e, v, 1.0, explore=True, own_velocity=u)
            b.learn_state(e, v, resp.velocity, e * 0.9, v, None, u, u)

    transitions(behavior, 30)
    path = tmp_path / "tf.ckpt"
    behavior.save(path, {"note": 1})
    loaded, meta = TargetFollowingBehavior.load(path, expected_config=cfg)
    assert meta == {"note": 1}
    transitions(behavior, 20)
    transitions(loaded, 20)
    np.testing.assert_array_equal(behavior.network._flat, loaded.network._flat)
    np.testing.assert_array_equal(behavior.network._opt.m, loaded.network._opt.m)
    assert behavior.network.rng.bit_generator.state == loaded.network.rng.bit_generator.state
    s = rng.uniform(-1, 1, (3, 3))
    np.testing.assert_array_equal(behavior.network.greedy_all(s), loaded.network.greedy_all(s))
    # A per-DOF file is not a one-network behavior's, and the other way round.
    per_dof = TargetFollowingBehavior(dataclasses.replace(cfg, network_per="dof"), seed=5)
    per_dof_path = tmp_path / "per_dof.ckpt"
    per_dof.save(per_dof_path)
    with pytest.raises(WeightsError, match="config differs"):
        TargetFollowingBehavior.load(per_dof_path, expected_config=cfg)
    with pytest.raises(ValueError, match="dofs must be"):
        TargetFollowingBehavior(cfg, seed=0, dofs=(0,))


def test_obstacle_avoidance_with_one_network_zeroes_unseen_axes() -> None:
    cfg = dataclasses.replace(
        learner_config("sonql-gap", "obstacle_avoidance"), network_per="behavior"
    )
    oa = ObstacleAvoidanceBehavior(cfg, seed=0)
    resp = oa.respond_state([2.0, 4.0, -4.0], 0.7)
    assert resp.velocity[1] == 0.0 and resp.velocity[2] == 0.0
    td = oa.learn_state([2.0, 4.0, -4.0], resp.velocity, [2.1, 4.0, -4.0])
    assert np.all(td == td[0]) and np.isfinite(td[0])


def test_train_with_one_network_per_behavior(tmp_path: Path) -> None:
    """`odin-mj train target-following --dof all --learner-set network_per="behavior"`: one
    network in the trial's file, and a per-DOF-only setting refused before any work."""
    from odin_mj.apps.train import train
    from odin_mj.apps.trial import TrainConfig

    cfg = TrainConfig(
        dof="all",
        trials=1,
        episodes=1,
        iterations=12,
        ground_truth=True,
        learner_overrides={"network_per": "behavior"},
    )
    result = train(cfg, tmp_path / "run", workers=1)
    assert result["config"]["nql"]["network_per"] == "behavior"
    assert len(result["trials"][0]["episode_rewards"]) == 1
    loaded, _ = TargetFollowingBehavior.load(tmp_path / "run" / "trials" / "trial_00.ckpt")
    assert loaded.network is not None
    json.loads((tmp_path / "run" / "convergence.json").read_text())
    with pytest.raises(ValueError, match="use --dof all"):
        TrainConfig(dof="x", learner_overrides={"network_per": "behavior"})


def test_recycling_reads_every_dof_row_of_the_newest_samples() -> None:
    """Unit recycling on one behavior network: each sample gives one row per DOF (its state,
    selector and that DOF's applied action); a saturated unit is renewed, Q kept."""
    learner = FactoredQLearner.for_behavior(_config(recycle_period=50, recycle_samples=40), 0)
    rng = np.random.default_rng(3)
    for _ in range(60):
        s = _states(rng)
        learner.update_all(s, learner.act_all(s), 1.0, _states(rng))
    rp = learner.replay
    idx = rp.newest(40)
    rows = learner.network_rows(rp.states[idx], rp.actions[idx])
    assert rows.shape == (40 * N_DOFS, learner.n_state + 1)
    newest = (rp.head - 1) % rp.count
    np.testing.assert_array_equal(rows[:N_DOFS, -1], rp.actions[newest])
    np.testing.assert_array_equal(rows[:N_DOFS, learner.n_full : -1], np.eye(N_DOFS))
    learner.params[1][5] = 40.0  # a first-layer unit saturated: constant output
    learner.params[0][5] = 0.0
    learner._form_online = None
    q = learner.q_all(rows[:, :-1])
    assert learner._recycle() == 1
    np.testing.assert_allclose(learner.q_all(rows[:, :-1]), q, atol=1e-5)
