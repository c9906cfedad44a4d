"""dm_control's side of pixels and rewards: ``dm_control.suite.wrappers.pixels.Wrapper`` on the
suite's tasks (a camera of our MJCF by name or id), the pixel tasks by ``suite.load``, and the
normalised reward through ``task_kwargs``."""

from __future__ import annotations

import numpy as np
import pytest
from dm_control.suite.wrappers import pixels

from odin_mj import suite
from odin_mj.sim import names
from odin_mj.sim.render import CameraRenderer
from odin_mj.tasks.gymnasium_render import camera_names
from odin_mj.tasks.pixels import IMAGE_KEY, SONAR_KEY


@pytest.mark.parametrize("task", suite.ALL_TASKS, ids="/".join)
def test_the_pixels_wrapper_renders_our_cameras(task) -> None:  # noqa: ANN001
    base = suite.load(*task, task_kwargs={"random": 0})
    front = camera_names(base.physics).index(names.FRONT_CAMERA)
    env = pixels.Wrapper(base, render_kwargs={"camera_id": front, "height": 84, "width": 84})
    assert env.observation_spec()["pixels"].shape == (84, 84, 3)
    time_step = env.reset()
    for _ in range(2):
        assert list(time_step.observation) == ["pixels"]
        image = time_step.observation["pixels"]
        assert image.shape == (84, 84, 3) and image.dtype == np.uint8 and image.std() > 0
        time_step = env.step(np.zeros(env.action_spec().shape))
    assert np.isfinite(time_step.reward)
    env.close()

    # By name, beside the task's own observation: the same pixels as the package's renderer.
    env = pixels.Wrapper(
        suite.load(*task, task_kwargs={"random": 0}),
        pixels_only=False,
        render_kwargs={"camera_id": names.CHASE_CAMERA, "height": 60, "width": 80},
    )
    time_step = env.reset()
    assert list(time_step.observation) == list(env.observation_spec())
    assert {"target_error", "pixels"} <= set(time_step.observation)
    reference = CameraRenderer(env.physics, names.CHASE_CAMERA, 80, 60)
    np.testing.assert_array_equal(time_step.observation["pixels"], reference.render())
    reference.close()
    env.close()


def test_the_pixel_tasks_load_by_name() -> None:
    assert ("odin", "follow_pixels") not in suite.ALL_TASKS  # unlisted, loadable by name
    env = suite.load("odin", "follow_pixels_sonar", task_kwargs={"random": 0})
    spec = env.observation_spec()
    assert list(spec) == [IMAGE_KEY, SONAR_KEY]
    assert spec[IMAGE_KEY].shape == (120, 160, 3) and spec[IMAGE_KEY].dtype == np.uint8
    time_step = env.reset()
    for _ in range(2):
        for key, value in time_step.observation.items():
            spec[key].validate(value)
        np.testing.assert_array_equal(time_step.observation[IMAGE_KEY], env.task.percept.frame)
        time_step = env.step(np.zeros(3))
    env.close()


@pytest.mark.parametrize("task", ["follow", "follow_x"])
def test_normalised_reward_through_task_kwargs(task) -> None:  # noqa: ANN001
    rewards = {}
    for normalize in (False, True):
        env = suite.load("odin", task, task_kwargs={"random": 3, "normalize_reward": normalize})
        env.reset()
        shape = env.action_spec().shape
        # Backing away loses the target: the rewards span the critic's range.
        rewards[normalize] = np.array([env.step(-np.ones(shape)).reward for _ in range(12)])
        env.close()
    raw = rewards[False]
    assert raw.min() < raw.max()
    np.testing.assert_array_equal(rewards[True], (raw + 1.0) / 2.0)
    assert rewards[True].min() >= 0.0 and rewards[True].max() <= 1.0
    with pytest.raises(TypeError, match="normalize_reward must be a bool"):
        suite.load("odin", task, task_kwargs={"normalize_reward": "yes"})
