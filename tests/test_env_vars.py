"""The environment variables the program depends on are checked with a one-line error naming
the variable and its allowed values: MUJOCO_GL (egl, osmesa, glfw or unset), a
PYOPENGL_PLATFORM that contradicts it, and the thread counts the package sets
(LP_NUM_THREADS, OPENCV_FOR_THREADS_NUM). Through the command line: exit status 2, one stderr
line, no traceback, before any command's module is imported. From Python: ``import odin_mj``
and the learning core work whatever the variables say; the first import of MuJoCo raises the
``ValueError``.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

import odin_mj


def _run(env_changes: dict[str, str], *argv: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "egl", **env_changes}
    if "PYOPENGL_PLATFORM" not in env_changes:
        env.pop("PYOPENGL_PLATFORM", None)
    return subprocess.run(
        [sys.executable, *argv], env=env, capture_output=True, text=True, timeout=60
    )


BAD = [
    ({"MUJOCO_GL": "bogus"}, "MUJOCO_GL='bogus' is not one of egl, osmesa, glfw"),
    ({"MUJOCO_GL": "EGL"}, "MUJOCO_GL='EGL' is not one of"),
    ({"MUJOCO_GL": ""}, "MUJOCO_GL='' is not one of"),
    ({"MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "osmesa"}, "PYOPENGL_PLATFORM='osmesa' contra"),
    ({"LP_NUM_THREADS": "many"}, "LP_NUM_THREADS='many' is not a thread count"),
    ({"OPENCV_FOR_THREADS_NUM": "-1"}, "OPENCV_FOR_THREADS_NUM='-1' is not a thread count"),
    ({"LP_NUM_THREADS": "100000"}, "an integer in 0..1024"),
]


@pytest.mark.parametrize(
    ("env", "says"), BAD, ids=[next(iter(e.values())) or "empty" for e, _ in BAD]
)
def test_a_bad_variable_ends_the_command_line_with_one_line(env, says, tmp_path):
    done = _run(
        env, "-m", "odin_mj.cli", "mission", "--no-video", "--seconds", "5", "--out", str(tmp_path)
    )
    lines = done.stderr.splitlines()
    assert done.returncode == 2, done.stderr
    assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    assert lines[0].startswith("odin-mj: error: environment variable "), lines[0]
    assert says in lines[0], lines[0]
    assert not any(tmp_path.iterdir())


def test_python_users_get_the_error_at_the_first_import_of_mujoco():
    script = (
        "import odin_mj\n"
        "from odin_mj.learning.config import NQLConfig\n"  # the learning core: no MuJoCo
        "NQLConfig()\n"
        "try:\n"
        "    import odin_mj.sim.physics\n"
        "except ValueError as exc:\n"
        "    print(exc)\n"
    )
    done = _run({"MUJOCO_GL": "bogus"}, "-c", script)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == (
        "environment variable MUJOCO_GL='bogus' is not one of egl, osmesa, glfw (or unset: egl)"
    )


@pytest.mark.parametrize(
    "env",
    [
        {"MUJOCO_GL": "egl"},
        {"MUJOCO_GL": "osmesa", "PYOPENGL_PLATFORM": "osmesa"},
        {"MUJOCO_GL": "glfw"},
        {"MUJOCO_GL": "egl", "LP_NUM_THREADS": "4", "OPENCV_FOR_THREADS_NUM": "0"},
    ],
    ids=lambda e: ",".join(f"{k}={v}" for k, v in e.items()),
)
def test_the_allowed_values_pass(env, monkeypatch):
    for name in ("PYOPENGL_PLATFORM", "LP_NUM_THREADS", "OPENCV_FOR_THREADS_NUM"):
        monkeypatch.delenv(name, raising=False)
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    odin_mj.check_environment()


def test_an_unset_mujoco_gl_is_egl(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)
    odin_mj.check_environment()
    monkeypatch.setenv("PYOPENGL_PLATFORM", "osmesa")
    with pytest.raises(ValueError, match="contradicts MUJOCO_GL='egl'"):
        odin_mj.check_environment()
