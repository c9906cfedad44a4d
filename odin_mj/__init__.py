"""odin-mj: a MuJoCo simulator and learning testbed for the spherical AUV ODIN."""

import os as _os

# Off-screen rendering without a display: EGL unless the user chose a backend.
# This must happen before mujoco is imported anywhere.
_os.environ.setdefault("MUJOCO_GL", "egl")
_os.environ.setdefault("PYOPENGL_PLATFORM", _os.environ["MUJOCO_GL"])

__version__ = "0.1.0"
