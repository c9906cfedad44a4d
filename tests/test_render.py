"""The off-screen renderer's output does not depend on how Mesa's CPU rasteriser is threaded.

odin_mj sets LP_NUM_THREADS=0 (draw in the calling thread) by default, because it is faster for
the onboard camera (odin_mj/__init__.py). Each case renders in a fresh process, since Mesa
reads the variable once, when the EGL display is created."""

import json
import os
import subprocess
import sys

import pytest

CHILD = r"""
import hashlib, json, sys
import numpy as np
from odin_mj.sim.physics import OdinPhysics
from odin_mj.sim.render import CameraRenderer

physics = OdinPhysics.from_pool()
d = physics.data
# ODIN 5 m behind the target, heading world +y (the camera's axis), slightly off-centre.
d.qpos[:3] = [0.4, -3.0, -3.8]
d.qpos[3:7] = [np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)]
d.mocap_pos[0] = [0.0, 2.0, -4.0]
physics.forward()
out = {}
for camera, (w, h) in (("front_camera", (160, 120)), ("chase_camera", (320, 180))):
    frame = CameraRenderer(physics, camera, w, h).render()
    red = int(((frame[..., 0] > 150) & (frame[..., 1] < 80)).sum())
    out[camera] = [hashlib.md5(frame.tobytes()).hexdigest(), red]
print(json.dumps(out))
"""


def _render(threads: str | None) -> dict:
    env = dict(os.environ)
    env.pop("LP_NUM_THREADS", None)
    if threads is not None:
        env["LP_NUM_THREADS"] = threads
    done = subprocess.run(
        [sys.executable, "-c", CHILD], capture_output=True, text=True, env=env, check=False
    )
    if done.returncode != 0:
        pytest.fail(f"render child failed: {done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_frames_are_identical_with_and_without_rasteriser_threads():
    default = _render(None)  # odin_mj's default, LP_NUM_THREADS=0
    threaded = _render("2")
    assert default == threaded
    assert default["front_camera"][1] > 50, "the target must be in the onboard frame"
    assert default["chase_camera"][1] > 20, "and in the chase camera's"


def test_the_package_default_is_single_threaded_unless_the_user_chose():
    code = "import os, odin_mj; print(os.environ['LP_NUM_THREADS'])"
    env = {k: v for k, v in os.environ.items() if k != "LP_NUM_THREADS"}
    run = lambda e: subprocess.run(  # noqa: E731
        [sys.executable, "-c", code], capture_output=True, text=True, env=e, check=True
    ).stdout.strip()
    assert run(env) == "0"
    assert run({**env, "LP_NUM_THREADS": "3"}) == "3"
