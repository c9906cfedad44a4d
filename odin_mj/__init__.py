"""odin-mj: a MuJoCo simulator and learning testbed for the spherical AUV ODIN."""

import os as _os
import sys as _sys

# Off-screen rendering without a display: EGL unless the user chose a backend.
# This must happen before mujoco is imported anywhere.
_os.environ.setdefault("MUJOCO_GL", "egl")
_os.environ.setdefault("PYOPENGL_PLATFORM", _os.environ["MUJOCO_GL"])
# Mesa's CPU rasteriser (llvmpipe, what EGL gives without a GPU) draws in the calling thread
# instead of handing tiles to a thread per core. Measured here: the 160x120 onboard frame every
# behavior period costs 1.46 ms instead of 2.22 ms, and training runs one process per core, so
# the threads only contend; a 640x360 video frame costs 9.4 ms instead of 8.0 ms. The pixels
# are the same (tests/test_render.py). GPU drivers ignore it; set LP_NUM_THREADS to override.
_os.environ.setdefault("LP_NUM_THREADS", "0")
# OpenCV's detector runs in the calling thread too. By default OpenCV keeps a worker thread per
# core, which on the 160x120 frame only contends with the other training process: with it, a
# training process used 10 % more CPU than wall time and ran 10-15 % fewer iterations per CPU
# second (docs/results/speed.md). The detections are the same
# (tests/test_render.py). It acts when odin_mj is imported before cv2; set OPENCV_FOR_THREADS_NUM
# to override.
_os.environ.setdefault("OPENCV_FOR_THREADS_NUM", "1")

__version__ = "0.1.0"

#: The values of MUJOCO_GL the package renders with (unset: egl): EGL (on the CPU through
#: Mesa's llvmpipe, or a GPU), OSMesa (Mesa's CPU rasteriser, Debian's libosmesa6) or GLFW (a
#: display). MuJoCo refuses an unknown value at its import, dm_control anything else.
GL_BACKENDS = ("egl", "osmesa", "glfw")
#: The thread counts the package sets (above) and a user may override: a count >= 0 (0: the
#: library's own choice) and at most this many.
THREAD_VARIABLES = ("LP_NUM_THREADS", "OPENCV_FOR_THREADS_NUM")
MAX_THREADS = 1024


def check_environment() -> None:
    """Refuse, with a one-line ``ValueError`` naming the variable and its allowed values, an
    environment the simulator cannot run in: a MUJOCO_GL other than those of ``GL_BACKENDS``,
    a PYOPENGL_PLATFORM that contradicts an EGL or OSMesa MUJOCO_GL (MuJoCo's backend then
    fails to load), or a thread count of ``THREAD_VARIABLES`` that is not an integer in
    [0, MAX_THREADS].

    Checked when MuJoCo is first imported after the package (``_CheckBeforeMujoco``) and when
    the command line starts (``odin_mj.cli.main``, exit status 2), not at
    ``import odin_mj``: the learning core and the behaviors never render and keep working.
    OMP_NUM_THREADS and MKL_NUM_THREADS are neither read nor set here (numpy's BLAS reads them
    itself)."""
    gl = _os.environ.get("MUJOCO_GL", "egl")
    if gl not in GL_BACKENDS:
        raise ValueError(
            f"environment variable MUJOCO_GL={gl!r} is not one of {', '.join(GL_BACKENDS)} "
            "(or unset: egl)"
        )
    platform = _os.environ.get("PYOPENGL_PLATFORM", gl)
    if gl in ("egl", "osmesa") and platform != gl:
        raise ValueError(
            f"environment variable PYOPENGL_PLATFORM={platform!r} contradicts MUJOCO_GL={gl!r}: "
            f"set it to {gl!r} or unset it"
        )
    for name in THREAD_VARIABLES:
        text = _os.environ.get(name)
        if text is not None and not (text.isdigit() and int(text) <= MAX_THREADS):
            raise ValueError(
                f"environment variable {name}={text!r} is not a thread count: an integer in "
                f"0..{MAX_THREADS} (0: the library's choice), or unset"
            )


# The task registry imports nothing of the simulator (and so nothing that reads the variables
# above): its Gymnasium ids are registered from it once gymnasium is imported (the entry point
# loads the simulator only when an environment is made).
from odin_mj.tasks.registry import register_gymnasium as _register_gymnasium  # noqa: E402


class _RegisterWhenGymnasiumLoads:
    """A ``sys.meta_path`` finder (importlib.abc.MetaPathFinder's protocol; the base class
    costs its import) that registers the environments once gymnasium is imported, whenever
    that is: importing gymnasium here would cost every ``import odin_mj`` ~0.1 s, and leave
    the package unimportable without it."""

    def find_spec(self, fullname, path, target=None):  # noqa: ANN001, ANN201
        if fullname != "gymnasium":
            return None
        import importlib.util

        _sys.meta_path.remove(self)  # once; the other finders locate gymnasium itself
        spec = importlib.util.find_spec(fullname)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return None  # absent (or unusual): the import goes on without us
        exec_module = spec.loader.exec_module

        def exec_and_register(module) -> None:  # noqa: ANN001
            exec_module(module)
            _register_gymnasium(module)

        spec.loader.exec_module = exec_and_register
        return spec


class _CheckBeforeMujoco:
    """A ``sys.meta_path`` finder that runs ``check_environment`` when MuJoCo is first
    imported: MuJoCo reads MUJOCO_GL at its import and refuses an unknown value with a
    RuntimeError that does not say what is allowed; this says it, as a ValueError. It finds
    nothing itself, and stays in ``sys.meta_path`` (removing itself while the import system
    walks the list would make it skip the next finder): after one passing check it only
    compares a name."""

    checked = False

    def find_spec(self, fullname, path, target=None):  # noqa: ANN001, ANN201, ARG002
        if fullname == "mujoco" and not self.checked:
            check_environment()
            self.checked = True
        return None


if "mujoco" not in _sys.modules and not any(
    isinstance(f, _CheckBeforeMujoco) for f in _sys.meta_path
):
    _sys.meta_path.insert(0, _CheckBeforeMujoco())

if "gymnasium" in _sys.modules:
    _register_gymnasium(_sys.modules["gymnasium"])
elif not any(isinstance(f, _RegisterWhenGymnasiumLoads) for f in _sys.meta_path):
    _sys.meta_path.insert(0, _RegisterWhenGymnasiumLoads())
