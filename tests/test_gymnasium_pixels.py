"""The pixel-observation environments: the onboard camera's frame as the observation, alone
(odin_mj/FollowPixels-v0) or beside the sonar ranges (odin_mj/FollowPixelsSonar-v0). Both API
checkers pass without a warning, the image is the frame the perception rendered for the period
(no second render), and SB3 trains on each."""

from __future__ import annotations

import dataclasses
import warnings

import gymnasium
import numpy as np
import pytest

import odin_mj  # noqa: F401  (registers the environments)
from odin_mj.tasks.faults import Faults
from odin_mj.tasks.mission import MissionConfig
from odin_mj.tasks.pixels import IMAGE_KEY, SONAR_KEY
from odin_mj.tasks.registry import FOLLOW_PIXELS, FOLLOW_PIXELS_SONAR, TASKS

_IDS = ("odin_mj/FollowPixels-v0", "odin_mj/FollowPixelsSonar-v0")
_IMAGE = gymnasium.spaces.Box(0, 255, (120, 160, 3), np.uint8)


def test_the_ids_and_their_spaces() -> None:
    assert (FOLLOW_PIXELS.gymnasium_id, FOLLOW_PIXELS_SONAR.gymnasium_id) == _IDS
    assert not FOLLOW_PIXELS.listed and not FOLLOW_PIXELS_SONAR.listed
    assert TASKS[("odin", "follow_pixels")] is FOLLOW_PIXELS
    env = gymnasium.make(_IDS[0])
    assert env.observation_space == _IMAGE
    assert env.action_space == gymnasium.spaces.Box(-1, 1, (3,), np.float32)
    env.close()
    env = gymnasium.make(_IDS[1])
    assert env.observation_space == gymnasium.spaces.Dict(
        {IMAGE_KEY: _IMAGE, SONAR_KEY: gymnasium.spaces.Box(0, 5, (8,), np.float32)}
    )
    env.close()


@pytest.mark.parametrize("env_id", _IDS)
def test_both_checkers_pass_without_a_warning(env_id) -> None:  # noqa: ANN001
    from gymnasium.utils.env_checker import check_env as gymnasium_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gymnasium.make(env_id)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            gymnasium_check_env(env.unwrapped)
            sb3_check_env(env)
    finally:
        env.close()
    assert [str(w.message) for w in caught] == []


def test_the_image_is_the_perceptions_frame_and_the_sonar_its_ranges() -> None:
    """One render a period: the observation is a copy of the frame the detector read, and
    the camera renders as often as in the vector task."""
    env = gymnasium.make(_IDS[1])
    task = env.unwrapped.task
    obs, _ = env.reset(seed=0)
    camera = task.perception.camera
    renders = []
    original = camera.render
    camera.render = lambda: renders.append(1) or original()
    for _ in range(3):
        obs, *_ = env.step(np.zeros(3, np.float32))
        frame = task.percept.frame
        np.testing.assert_array_equal(obs[IMAGE_KEY], frame)
        assert obs[IMAGE_KEY] is not frame and obs[IMAGE_KEY].std() > 0
        ranges = np.where(np.isfinite(task.percept.sonar_ranges), task.percept.sonar_ranges, 5.0)
        np.testing.assert_allclose(obs[SONAR_KEY], ranges, rtol=1e-6)
    assert len(renders) == 3
    assert task.percept.target.visible  # the pixels hold the target the reward is about
    env.close()


def test_a_blacked_out_camera_gives_a_black_image_and_ground_truth_is_refused() -> None:
    env = gymnasium.make(_IDS[0], faults=Faults(camera_blackout=(0.0, 100.0)))
    env.reset(seed=0)
    obs, reward, *_ = env.step(np.zeros(3, np.float32))
    assert obs.shape == (120, 160, 3) and not obs.any() and reward == -1.0
    env.close()
    config = MissionConfig()
    config = dataclasses.replace(
        config, perception=dataclasses.replace(config.perception, ground_truth=True)
    )
    with pytest.raises(ValueError, match="needs the camera"):
        gymnasium.make(_IDS[0], task_kwargs={"config": config})


@pytest.mark.parametrize(
    ("env_id", "policy"), [(_IDS[0], "CnnPolicy"), (_IDS[1], "MultiInputPolicy")]
)
def test_sb3_ppo_learns_on_pixels(env_id, policy) -> None:  # noqa: ANN001
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    env = gymnasium.make(env_id)
    model = PPO(policy, env, n_steps=32, batch_size=16, n_epochs=1, seed=0, device="cpu")
    model.learn(64)
    assert model.num_timesteps == 64
    env.close()
