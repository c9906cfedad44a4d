"""The mission environment passes the checks dm_control's own suite tests make."""

import numpy as np
import pytest

from odin_mj.tasks import suite


@pytest.fixture(scope="module")
def env():
    return suite.load("odin", "follow", task_kwargs={"random": 0, "time_limit": 6.0})


def _run(env, seed, steps=5):
    env.task.random.seed(seed)
    ts = env.reset()
    obs = [ts.observation]
    rng = np.random.default_rng(seed)
    spec = env.action_spec()
    for _ in range(steps):
        ts = env.step(rng.uniform(spec.minimum, spec.maximum, spec.shape))
        obs.append(ts.observation)
    return obs, ts


def test_observations_match_spec_and_are_finite(env):
    spec = env.observation_spec()
    obs, ts = _run(env, 1)
    for o in obs:
        assert set(o) == set(spec)
        for k, v in o.items():
            assert v.shape == spec[k].shape, k
            assert np.isfinite(v).all(), k
    assert ts.reward is not None and -1.0 <= ts.reward <= 1.0


def test_consecutive_observations_share_no_memory(env):
    obs, _ = _run(env, 2, steps=2)
    for k in obs[0]:
        assert not np.shares_memory(obs[0][k], obs[1][k]), k


def test_same_seed_same_trajectory(env):
    a, _ = _run(env, 3)
    b, _ = _run(env, 3)
    for oa, ob in zip(a, b, strict=True):
        for k in oa:
            np.testing.assert_array_equal(oa[k], ob[k])


def test_episode_ends_at_time_limit(env):
    env.reset()
    ts = None
    for _ in range(6):
        ts = env.step(np.zeros(3))
    assert ts.last()


def test_unknown_environment_and_bad_actions_are_refused(env):
    with pytest.raises(ValueError):
        suite.load("odin", "swim")
    env.reset()
    with pytest.raises(ValueError):
        env.step(np.array([np.nan, 0.0, 0.0]))


def test_behavior_controller_acts_on_observations_like_the_mission_agent():
    """The controller sees only the observation, yet decides as BehaviorAgent does on the
    percept behind it; in closed loop it keeps the target in view."""
    env = suite.load("odin", "follow", task_kwargs={"random": 4, "time_limit": 30.0})
    policy = suite.BehaviorController()
    ts = env.reset()
    visible = []
    while not ts.last():
        action = policy(ts)
        expected = policy.agent.command(policy.agent.act(env.task.percept))
        np.testing.assert_allclose(action, expected, atol=1e-12)
        assert np.linalg.norm(action) <= 1.0 + 1e-9
        ts = env.step(action)
        visible.append(ts.observation["target_visible"][0])
    assert len(visible) == 30 and np.mean(visible) == 1.0


def test_flat_observation_spec_matches_the_flat_observation():
    env = suite.load(
        "odin",
        "follow",
        task_kwargs={"random": 0, "time_limit": 3.0},
        environment_kwargs={"flat_observation": True},
    )
    spec = env.observation_spec()
    ts = env.reset()
    assert set(spec) == set(ts.observation) == {"observations"}
    assert spec["observations"].shape == ts.observation["observations"].shape == (22,)
    assert spec["observations"].dtype == ts.observation["observations"].dtype


def test_follow_x_observations_with_and_without_own_velocity():
    with_own = suite.load("odin", "follow_x", task_kwargs={"random": 0})
    assert list(with_own.observation_spec()) == ["target_error", "target_velocity", "velocity_body"]
    without = suite.load(
        "odin",
        "follow_x",
        task_kwargs={"random": 0, "own_velocity": False, "saturated_reset": False},
    )
    assert list(without.observation_spec()) == ["target_error", "target_velocity"]
    assert not without.task.config.saturated_counts_as_lost
    assert with_own.task.config.saturated_counts_as_lost
    ts = without.step(np.array([0.5]))  # the first step resets
    assert set(ts.observation) == set(without.observation_spec())
    ts = without.step(np.array([0.5]))
    assert ts.observation["target_error"].shape == (1,)


def test_a_random_state_seeds_the_whole_environment():
    def first(seed):
        env = suite.load("odin", "follow", task_kwargs={"random": np.random.RandomState(seed)})
        return env.reset().observation, env.task.path_time

    (a, ta), (b, tb), (_, tc) = first(7), first(7), first(8)
    assert ta == tb != tc
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


def test_reward_colours_the_hull_only_when_asked():
    env = suite.load("odin", "follow", task_kwargs={"random": 0}, visualize_reward=True)
    colours = env.physics.named.model.mat_rgba
    env.reset()  # at the desired place: reward 1, the highlight
    np.testing.assert_allclose(colours["self"], colours["self_highlight"])
    np.testing.assert_allclose(colours["target"], colours["target_default"])  # never tinted
    plain = suite.load("odin", "follow", task_kwargs={"random": 0})
    plain.reset()
    np.testing.assert_allclose(
        plain.physics.named.model.mat_rgba["self"],
        plain.physics.named.model.mat_rgba["self_default"],
    )


def test_the_percept_is_public_and_read_only_and_close_releases_the_perception():
    env = suite.load("odin", "follow", task_kwargs={"random": 1, "time_limit": 3.0})
    task = env.task
    assert task.percept is None and task.perception is None  # made at the first reset
    ts = env.reset()
    np.testing.assert_array_equal(ts.observation["target_error"], task.percept.target.error)
    with pytest.raises(AttributeError):
        task.percept = None
    first = task.perception
    task.close()
    assert task.perception is None
    ts = env.reset()  # the next reset makes a new one
    assert task.perception is not None and task.perception is not first
    np.testing.assert_array_equal(ts.observation["target_error"], task.percept.target.error)
    task.reseed(5)
    assert task.seed == 5 and task.perception is None
    env.close()


def test_the_suite_tables_are_the_registrys():
    assert set(suite.ALL_TASKS) <= set(suite.SUITE)
    env = suite.SUITE[("odin", "follow_x")](random=0, time_limit=2.0)
    assert list(env.action_spec().shape) == [1]
    env.close()
