"""Render an MP4: the mission with its video, or a scripted rollout.

``odin-mj mission`` writes ``mission.mp4`` (a chase view, ODIN's camera with the detector's
blob and the behaviors' activations) beside its metrics and figures; ``odin-mj rollout`` drives
the low-level loop through scripted velocity set-points and writes ``rollout.mp4`` and a
tracking plot. Rendering is off-screen (``MUJOCO_GL=egl`` by default, ``osmesa`` works too).

    python examples/render_video.py [--what mission|rollout] [--seconds 60] [--out DIR] [--short]
"""

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo is imported

from odin_mj.cli import main as odin_mj  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--what", choices=("mission", "rollout"), default="mission")
    parser.add_argument("--seconds", type=float, default=60.0, help="simulated seconds")
    parser.add_argument("--out", type=Path, default=Path("runs/video"), help="output folder")
    parser.add_argument("--short", action="store_true", help="3 s of video (a smoke test)")
    args = parser.parse_args()
    seconds = 3.0 if args.short else args.seconds

    status = odin_mj([args.what, "--seconds", str(seconds), "--out", str(args.out)])
    if status:
        raise SystemExit(status)
    video = args.out / f"{args.what}.mp4"
    print(f"{video}: {video.stat().st_size / 1e3:.0f} kB")


if __name__ == "__main__":
    main()
