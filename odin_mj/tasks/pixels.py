"""Target following seen through ODIN's onboard camera: the observation is the image itself.

- ``FollowPixels``: ``Follow`` (the mission's target following, its action, reward and
  episodes) whose observation is ``image``, the front camera's frame (H x W x 3 uint8, the
  perception's ``camera_width`` x ``camera_height``, 160 x 120 by default: the frame the
  detector segments).
- ``FollowPixelsSonar``: the same with ``sonar``, the eight sonar ranges (m; no return reads
  5 m, ``SONAR_ECHO_LIMIT_M``), beside it.

The frame is the one the perception already rendered for the period (``Percept.frame``): the
camera renders once a period whichever observation the task gives, and the image carries the
perception's turbidity and noise when they are set. While the camera is blacked out (the
``camera_blackout`` fault) the image is black: the camera gives nothing. The reward still comes
from the detector (Table II's critic), as in ``Follow``: these tasks ask a learner to find the
target in the pixels that the detector reads. A ground-truth perception renders no camera, so it
is refused.

Declared in ``odin_mj.tasks.registry`` (``odin/follow_pixels`` and ``odin/follow_pixels_sonar``,
``odin_mj/FollowPixels-v0`` and ``odin_mj/FollowPixelsSonar-v0``): ``suite.load`` builds them by
name; they are not in the suite's listed tables, whose observations are vectors.
"""

from __future__ import annotations

import collections
from typing import Any

import numpy as np
from dm_env import specs

from odin_mj.sim.names import N_SONARS
from odin_mj.sim.physics import SONAR_ECHO_LIMIT_M
from odin_mj.tasks.follow import Follow
from odin_mj.tasks.mission import MissionConfig

__all__ = ["IMAGE_KEY", "SONAR_KEY", "FollowPixels", "FollowPixelsSonar"]

#: The observation key of the onboard camera's image.
IMAGE_KEY = "image"
#: The observation key of the eight sonar ranges.
SONAR_KEY = "sonar"


class FollowPixels(Follow):
    """``Follow`` observed through the onboard camera alone (module docstring)."""

    def __init__(self, config: MissionConfig, *args: Any, **kwargs: Any) -> None:
        """``Follow``'s arguments; the perception must render the camera."""
        if config.perception.ground_truth:
            raise ValueError("a pixel task needs the camera: the perception's ground_truth is on")
        super().__init__(config, *args, **kwargs)
        perception = config.perception
        self.image_shape = (perception.camera_height, perception.camera_width, 3)

    def _image(self) -> np.ndarray:
        frame = self._percept.frame
        if frame is None:  # the camera is blacked out: no image this period
            return np.zeros(self.image_shape, dtype=np.uint8)
        return np.array(frame, dtype=np.uint8)

    def observation_spec(self, physics) -> collections.OrderedDict:  # noqa: ANN001
        image = specs.BoundedArray(self.image_shape, np.uint8, 0, 255, name=IMAGE_KEY)
        return collections.OrderedDict([(IMAGE_KEY, image)])

    def get_observation(self, physics) -> collections.OrderedDict:  # noqa: ANN001
        return collections.OrderedDict([(IMAGE_KEY, self._image())])


class FollowPixelsSonar(FollowPixels):
    """``FollowPixels`` with the eight sonar ranges beside the image (module docstring)."""

    def observation_spec(self, physics) -> collections.OrderedDict:  # noqa: ANN001
        spec = super().observation_spec(physics)
        spec[SONAR_KEY] = specs.BoundedArray(
            (N_SONARS,), np.float64, 0.0, SONAR_ECHO_LIMIT_M, name=SONAR_KEY
        )
        return spec

    def get_observation(self, physics) -> collections.OrderedDict:  # noqa: ANN001
        observation = super().get_observation(physics)
        ranges = np.asarray(self._percept.sonar_ranges, dtype=float)
        ranges = np.where(np.isfinite(ranges), ranges, SONAR_ECHO_LIMIT_M)
        observation[SONAR_KEY] = np.clip(ranges, 0.0, SONAR_ECHO_LIMIT_M)
        return observation
