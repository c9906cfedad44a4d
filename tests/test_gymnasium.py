"""The Gymnasium environments: both API checkers without a warning, the Fig. 11 episode rules,
and SB3's PPO and DQN training on them unchanged."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest

import odin_mj  # noqa: F401  (registers the environments)
from odin_mj.sim import names
from odin_mj.sim.render import CameraRenderer
from odin_mj.tasks.follow import NORMALIZED_REWARD_RANGE, REWARD_RANGE
from odin_mj.tasks.gymnasium_render import camera_names, display_available
from odin_mj.tasks.registry import TASKS

#: (id, make kwargs): both environments and the discrete FollowX (DQN's).
_VARIANTS = [
    ("odin_mj/Follow-v0", {}),
    ("odin_mj/FollowX-v0", {}),
    ("odin_mj/FollowX-v0", {"discrete_actions": 21}),
    ("odin_mj/FollowX-v0", {"discrete_actions": 21, "own_velocity": False}),
]


def _ids(variant) -> str:  # noqa: ANN001
    env_id, kwargs = variant
    return env_id.split("/")[1] + "".join(f"-{k}={v}" for k, v in kwargs.items())


@pytest.mark.parametrize("variant", _VARIANTS, ids=[_ids(v) for v in _VARIANTS])
def test_both_checkers_pass_without_a_warning(variant) -> None:  # noqa: ANN001
    from gymnasium.utils.env_checker import check_env as gymnasium_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env_id, kwargs = variant
    env = gymnasium.make(env_id, **kwargs)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            gymnasium_check_env(env.unwrapped)
            sb3_check_env(env)
    finally:
        env.close()
    assert [str(w.message) for w in caught] == []


def test_spaces_and_bounds() -> None:
    env = gymnasium.make("odin_mj/Follow-v0")
    space = env.observation_space
    assert space.shape == (22,) and space.dtype == np.float32
    # target error, speed, visible, obstacle centre, activation, 8 sonars, own velocity
    np.testing.assert_allclose(space.high[:7], [3, 3, 3, 0.3, 0.3, 0.3, 1], rtol=1e-6)
    np.testing.assert_allclose(space.high[7:], [4, 4, 4, 1] + [5] * 8 + [1, 1, 1], rtol=1e-6)
    assert env.action_space == gymnasium.spaces.Box(-1, 1, (3,), np.float32)
    env.close()
    x = gymnasium.make("odin_mj/FollowX-v0", discrete_actions=21)
    assert x.action_space == gymnasium.spaces.Discrete(21)
    np.testing.assert_allclose(x.unwrapped.levels, np.linspace(-1, 1, 21))
    assert x.observation_space.shape == (3,)  # x_t, v_xt, u_x (Table II + own velocity)
    x.close()


def test_fig11_episode_replacements_and_fresh_start() -> None:
    """Backing away saturates the error: the task re-places ODIN (a truncation whose next
    reset keeps the episode's count), and the episode ends after its periods with the sum of
    its rewards; the reset after that is a fresh start."""
    env = gymnasium.make("odin_mj/FollowX-v0", periods_per_episode=40)
    obs, info = env.reset(seed=3)
    assert info["fresh_start"]
    rewards, replaced, fresh_flags, end = [], 0, [], None
    while end is None:
        obs, reward, terminated, truncated, info = env.step(np.array([-1.0], np.float32))
        rewards.append(reward)
        assert not terminated
        assert info["critic"].shape == (3,) and info["critic"][0] == reward
        if truncated:
            if "fig11_episode_return" in info:
                end = info
            else:
                assert info["replaced"] and info["end_reason"] == "lost"
                replaced += 1
                obs, info = env.reset()
                fresh_flags.append(info["fresh_start"])
    assert replaced >= 1 and fresh_flags == [False] * replaced
    assert end["period"] == 40 and len(rewards) == 40
    assert end["fig11_episode_return"] == pytest.approx(sum(rewards))
    _, info = env.reset()
    assert info["fresh_start"] and info["period"] == 0
    env.close()


def test_same_seed_same_trajectory_and_rgb_render() -> None:
    env = gymnasium.make("odin_mj/Follow-v0", render_mode="rgb_array", width=64, height=48)
    runs = []
    for _ in range(2):
        env.action_space.seed(5)
        obs, _ = env.reset(seed=11)
        seq = [obs]
        for _ in range(4):
            seq.append(env.step(env.action_space.sample())[0])
        runs.append(np.array(seq))
    np.testing.assert_array_equal(runs[0], runs[1])
    frame = env.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.std() > 0
    env.close()


def test_sb3_ppo_and_dqn_learn() -> None:
    import torch
    from stable_baselines3 import DQN, PPO

    torch.set_num_threads(1)
    env = gymnasium.make("odin_mj/Follow-v0")
    PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=2, seed=0, device="cpu").learn(256)
    env.close()
    env = gymnasium.make("odin_mj/FollowX-v0", discrete_actions=21)
    model = DQN(
        "MlpPolicy",
        env,
        learning_starts=0,
        buffer_size=1000,
        batch_size=32,
        train_freq=1,
        target_update_interval=100,
        seed=0,
        device="cpu",
    )
    model.learn(256)
    assert model.num_timesteps == 256
    env.close()


def test_render_modes_cameras_and_the_old_size_names() -> None:
    """The default frame is the chase camera's at 320 x 240, as before the options; a camera
    picked by name or id gives the same pixels; the old size names warn and still work; depth
    is metres along the camera's axis."""
    env = gymnasium.make("odin_mj/Follow-v0", render_mode="rgb_array")
    env.reset(seed=2)
    physics = env.unwrapped.dm_env.physics
    reference = CameraRenderer(physics, names.CHASE_CAMERA, 320, 240)
    np.testing.assert_array_equal(env.render(), reference.render())
    reference.close()
    cameras = camera_names(physics)
    assert {names.CHASE_CAMERA, names.OVERVIEW_CAMERA, names.FRONT_CAMERA} <= set(cameras)
    env.close()

    frames = []
    for kwargs in (
        {"camera_name": names.FRONT_CAMERA},
        {"camera_id": cameras.index(names.FRONT_CAMERA)},
        {"camera_id": np.int64(cameras.index(names.FRONT_CAMERA))},
    ):
        env = gymnasium.make(
            "odin_mj/Follow-v0", render_mode="rgb_array", width=80, height=60, **kwargs
        )
        env.reset(seed=2)
        frames.append(env.render())
        env.close()
    assert frames[0].shape == (60, 80, 3) and frames[0].std() > 0
    np.testing.assert_array_equal(frames[0], frames[1])
    np.testing.assert_array_equal(frames[0], frames[2])

    with pytest.warns(DeprecationWarning) as caught:
        old = gymnasium.make(
            "odin_mj/Follow-v0", render_mode="rgb_array", render_width=80, render_height=60
        )
    assert [str(w.message).split(":")[0] for w in caught] == [
        "render_width is deprecated",
        "render_height is deprecated",
    ]
    assert old.unwrapped.render_size == (80, 60)
    old.close()

    env = gymnasium.make(
        "odin_mj/Follow-v0", render_mode="depth_array", camera_name=names.FRONT_CAMERA
    )
    env.reset(seed=2)
    depth = env.render()
    assert depth.shape == (240, 320) and depth.dtype == np.float32
    # The target ball (0.25 m radius) sits 5 m ahead of the hull centre, 4.7 m from the camera.
    assert 4.3 < depth.min() < 4.6 and depth.max() > 5.0
    env.close()


def test_human_mode_without_a_display_says_what_to_do(monkeypatch) -> None:  # noqa: ANN001
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert not display_available(platform="linux")
    assert display_available({"DISPLAY": ":0"}, "linux") and display_available({}, "darwin")
    with pytest.raises(ValueError, match="needs a display.*DISPLAY.*render_mode='rgb_array'"):
        gymnasium.make("odin_mj/Follow-v0", render_mode="human")
    # The checker is offered only the modes this machine can render.
    env = gymnasium.make("odin_mj/FollowX-v0")
    assert env.unwrapped.metadata["render_modes"] == ["rgb_array", "depth_array"]
    assert "human" in type(env.unwrapped).metadata["render_modes"]
    env.close()


class _FakeViewer:
    """What the environment uses of ``mujoco.viewer.launch_passive``'s handle, recorded."""

    def __init__(self, model, data, **kwargs) -> None:  # noqa: ANN001, ANN003
        import contextlib

        import mujoco

        self.kwargs, self.syncs, self.closed = kwargs, 0, False
        self.cam, self.opt = mujoco.MjvCamera(), mujoco.MjvOption()
        self.lock = contextlib.nullcontext

    def is_running(self) -> bool:
        return not self.closed

    def sync(self) -> None:
        self.syncs += 1

    def close(self) -> None:
        self.closed = True


def test_human_mode_drives_the_passive_viewer(monkeypatch) -> None:  # noqa: ANN001
    """Where a display exists, the viewer opens at the first reset on the chosen camera and is
    updated after every reset and step (the display itself is stood in for)."""
    import mujoco
    import mujoco.viewer

    viewers = []
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(
        mujoco.viewer,
        "launch_passive",
        lambda *a, **k: viewers.append(_FakeViewer(*a, **k)) or viewers[-1],
    )
    env = gymnasium.make("odin_mj/Follow-v0", render_mode="human", camera_name="overview_camera")
    assert viewers == []  # nothing opens before the first reset
    env.reset(seed=0)
    env.step(np.zeros(3, np.float32))
    assert env.render() is None
    (viewer,) = viewers
    model = env.unwrapped.dm_env.physics.model.ptr
    assert viewer.cam.type == mujoco.mjtCamera.mjCAMERA_FIXED
    assert viewer.cam.fixedcamid == mujoco.mj_name2id(
        model, mujoco.mjtObj.mjOBJ_CAMERA, "overview_camera"
    )
    assert not viewer.opt.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER]
    assert viewer.syncs == 3  # reset, step, render
    env.close()
    assert viewer.closed


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"discrete_actions": "5"}, TypeError, "discrete_actions must be an integer"),
        ({"discrete_actions": 2.7}, TypeError, "discrete_actions must be an integer"),
        ({"discrete_actions": 21.0}, TypeError, "discrete_actions must be an integer"),
        ({"discrete_actions": True}, TypeError, "discrete_actions must be an integer"),
        ({"discrete_actions": 1}, ValueError, "discrete_actions must be an integer >= 2"),
        ({"discrete_actions": 1002}, ValueError, "discrete_actions=1002 is above the cap of 1001"),
        ({"periods_per_episode": "40"}, TypeError, "periods_per_episode must be an integer"),
        ({"periods_per_episode": 0}, ValueError, "periods_per_episode must be an integer >= 1"),
        ({"periods_per_episode": 10**6}, ValueError, "periods_per_episode=1000000 is above"),
        ({"width": 64.0, "render_mode": "rgb_array"}, TypeError, "width must be an integer"),
        ({"height": 0}, ValueError, "height must be an integer >= 1"),
        ({"width": 10**5}, ValueError, "width=100000 is above the cap of 4096 px"),
        ({"width": 64, "render_width": 64}, ValueError, "width or render_width"),
        pytest.param(
            {"render_mode": "rgb"},
            ValueError,
            "render_mode must be None or one of",
            marks=pytest.mark.filterwarnings("ignore:.*not in the possible render_modes"),
        ),
        ({"camera_name": "nose"}, ValueError, "no camera 'nose'.*chase_camera"),
        ({"camera_name": 3}, TypeError, "camera_name must be a string"),
        ({"camera_id": 99}, ValueError, "camera_id must be one of"),
        ({"camera_id": "1"}, TypeError, "camera_id must be an integer"),
        ({"camera_id": 0, "camera_name": "chase_camera"}, ValueError, "not both"),
        ({"own_velocity": "yes"}, TypeError, "own_velocity must be a bool"),
        ({"own_velocity": 1}, TypeError, "own_velocity must be a bool"),
        ({"normalize_reward": 1.0}, TypeError, "normalize_reward must be a bool"),
        ({"stop_when_unseen": None}, TypeError, "stop_when_unseen must be a bool"),
        ({"task_kwargs": [("random", 0)]}, TypeError, "task_kwargs must be a dict"),
    ],
    ids=lambda v: "-".join(f"{k}={v[k]!r}" for k in v) if isinstance(v, dict) else None,
)
def test_keyword_arguments_are_checked(kwargs, error, match) -> None:  # noqa: ANN001
    with pytest.raises(error, match=match):
        gymnasium.make("odin_mj/FollowX-v0", **kwargs)


def test_numpy_integers_and_bools_are_accepted() -> None:
    env = gymnasium.make(
        "odin_mj/FollowX-v0",
        discrete_actions=np.int32(21),
        periods_per_episode=np.int64(40),
        own_velocity=np.bool_(False),
    )
    assert env.action_space == gymnasium.spaces.Discrete(21)
    assert env.unwrapped.periods_per_episode == 40 and env.observation_space.shape == (2,)
    env.close()


def test_registered_time_limit_is_the_tasks_episode_and_agrees_with_it() -> None:
    """Every id's max_episode_steps is its task's periods_per_episode. TimeLimit counts from
    every reset, the re-placements' included, so it truncates only with the environment's own
    end of the episode: a backing-away run with both at 30 periods re-places ODIN several times
    and still ends once, at period 30, with the episode's return."""
    for spec in TASKS.values():
        if spec.gymnasium_id is not None:
            registered = gymnasium.spec(spec.gymnasium_id).max_episode_steps
            assert registered == spec.periods_per_episode
    assert gymnasium.spec("odin_mj/Follow-v0").max_episode_steps == 600
    assert gymnasium.spec("odin_mj/FollowX-v0").max_episode_steps == 1000
    env = gymnasium.make("odin_mj/FollowX-v0", periods_per_episode=30, max_episode_steps=30)
    env.reset(seed=3)
    steps, replaced = 0, 0
    while True:
        _, _, terminated, truncated, info = env.step(np.array([-1.0], np.float32))
        steps += 1
        assert not terminated
        if truncated and "fig11_episode_return" not in info:
            assert info["replaced"]
            replaced += 1
            env.reset()
        elif truncated:
            break
    assert steps == 30 and replaced >= 1 and info["period"] == 30
    env.close()


def test_normalised_reward_is_the_critic_moved_into_0_1() -> None:
    assert REWARD_RANGE == (-1.0, 1.0) and NORMALIZED_REWARD_RANGE == (0.0, 1.0)
    rewards = {}
    for normalize in (False, True):
        env = gymnasium.make("odin_mj/Follow-v0", normalize_reward=normalize)
        assert env.unwrapped.task.reward_range == (
            NORMALIZED_REWARD_RANGE if normalize else REWARD_RANGE
        )
        env.action_space.seed(1)
        env.reset(seed=4)
        rewards[normalize] = [env.step(env.action_space.sample())[1] for _ in range(8)]
        env.close()
    raw = np.array(rewards[False])
    assert raw.min() < raw.max()  # the run scores more than one value
    np.testing.assert_array_equal(rewards[True], (raw + 1.0) / 2.0)
    assert 0.0 <= min(rewards[True]) and max(rewards[True]) <= 1.0
