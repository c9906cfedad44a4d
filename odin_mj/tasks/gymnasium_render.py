"""What the Gymnasium environments render (``odin_mj.tasks.gymnasium_env``), in Gymnasium's
MuJoCo conventions (its v5 environments' ``render_mode``, ``width``, ``height``,
``camera_name`` and ``camera_id``):

- ``"rgb_array"``: ``render()`` returns the camera's image, H x W x 3 uint8;
- ``"depth_array"``: ``render()`` returns its depth image, H x W float32, each pixel's distance
  along the camera's axis in metres (``CameraRenderer.depth``);
- ``"human"``: MuJoCo's passive viewer (``mujoco.viewer.launch_passive``) looks through the
  camera and is updated after every reset and step; ``render()`` returns None. It needs a
  display: without one (on Linux, neither ``DISPLAY`` nor ``WAYLAND_DISPLAY`` set) the
  environment is refused with a ValueError that says so.

The camera: any camera of the scene (models/pool.xml and models/odin.xml: ``chase_camera``
(default), ``overview_camera``, ODIN's ``front_camera`` and the sonar beams'), by name or by
MuJoCo id; the default frame is the chase camera's at 320 x 240. As the other cameras of the
package, the renders leave out the sonar rays and the sites (``scene_option``), and the front
camera leaves out the vehicle's own geoms (``onboard_camera``: the same pixels, cheaper).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping

import mujoco
import numpy as np

from odin_mj.sim import names
from odin_mj.sim.render import CameraRenderer, onboard_camera, scene_option

__all__ = [
    "DEFAULT_CAMERA",
    "DEFAULT_HEIGHT",
    "DEFAULT_WIDTH",
    "RENDER_MODES",
    "GymRenderer",
    "camera_names",
    "display_available",
    "resolve_camera",
]

#: The ``render_mode`` values (besides None).
RENDER_MODES = ("rgb_array", "depth_array", "human")
#: The camera rendered when none is named: it follows ODIN from behind and above.
DEFAULT_CAMERA = names.CHASE_CAMERA
DEFAULT_WIDTH = 320  #: px
DEFAULT_HEIGHT = 240  #: px


def camera_names(physics) -> tuple[str, ...]:  # noqa: ANN001
    """The scene's cameras in MuJoCo's id order (a camera's id is its index here)."""
    model = physics.model.ptr
    return tuple(
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) or "" for i in range(model.ncam)
    )


def resolve_camera(physics, camera_name: str | None, camera_id: int | None) -> str:  # noqa: ANN001
    """The name of the camera ``camera_name`` or ``camera_id`` picks (at most one of them; the
    default camera for neither); ValueError naming the scene's cameras for an unknown one."""
    cameras = camera_names(physics)
    if camera_name is not None and camera_id is not None:
        raise ValueError("give camera_name or camera_id, not both")
    if camera_name is not None:
        if not isinstance(camera_name, str):
            raise TypeError(f"camera_name must be a string, got {type(camera_name).__name__}")
        if not camera_name or camera_name not in cameras:
            raise ValueError(f"no camera {camera_name!r} in the scene; have {list(cameras)}")
        return camera_name
    if camera_id is not None:
        if not 0 <= camera_id < len(cameras) or not cameras[camera_id]:
            raise ValueError(
                f"camera_id must be one of 0..{len(cameras) - 1} (a named camera), got "
                f"{camera_id}; the cameras in id order: {list(cameras)}"
            )
        return cameras[camera_id]
    return DEFAULT_CAMERA


def display_available(
    environ: Mapping[str, str] = os.environ, platform: str = sys.platform
) -> bool:
    """Whether a window can open: on Linux and the BSDs an X11 or Wayland display must be named
    (``DISPLAY`` or ``WAYLAND_DISPLAY``); macOS and Windows always have their desktop."""
    if platform.startswith(("darwin", "win")):
        return True
    return bool(environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"))


class GymRenderer:
    """One environment's renders in one ``render_mode`` (module docstring); the renderer or
    the viewer opens at the first ``render``."""

    def __init__(self, physics, mode: str, camera: str, width: int, height: int) -> None:  # noqa: ANN001
        if mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be None or one of {RENDER_MODES}, got {mode!r}")
        if mode == "human" and not display_available():
            raise ValueError(
                "render_mode='human' opens MuJoCo's viewer, which needs a display, and none is "
                "set (DISPLAY and WAYLAND_DISPLAY are empty): use render_mode='rgb_array' "
                "(or 'depth_array') and render() for off-screen frames"
            )
        self.physics = physics
        self.mode = mode
        self.camera = camera
        self.width, self.height = width, height
        self._camera: CameraRenderer | None = None
        self._viewer = None

    def render(self) -> np.ndarray | None:
        """The frame (``rgb_array``, ``depth_array``), or the viewer updated (``human``)."""
        if self.mode == "human":
            self._show()
            return None
        if self._camera is None:
            if self.camera == names.FRONT_CAMERA:
                self._camera = onboard_camera(self.physics, self.width, self.height)
            else:
                self._camera = CameraRenderer(self.physics, self.camera, self.width, self.height)
        return self._camera.render() if self.mode == "rgb_array" else self._camera.depth()

    def _show(self) -> None:
        if self._viewer is None:
            import mujoco.viewer  # its window toolkit loads only where a viewer is asked for

            model, data = self.physics.model.ptr, self.physics.data.ptr
            viewer = mujoco.viewer.launch_passive(
                model, data, show_left_ui=False, show_right_ui=False
            )
            with viewer.lock():
                viewer.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
                viewer.cam.fixedcamid = mujoco.mj_name2id(
                    model, mujoco.mjtObj.mjOBJ_CAMERA, self.camera
                )
                option = scene_option()
                viewer.opt.flags[:] = option.flags
                viewer.opt.sitegroup[:] = option.sitegroup
            self._viewer = viewer
        if self._viewer.is_running():  # the user may have closed the window
            self._viewer.sync()

    def close(self) -> None:
        """Release the renderer and close the viewer's window."""
        if self._camera is not None:
            self._camera.close()
            self._camera = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
