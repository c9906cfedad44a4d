"""A fault scenario: a failed thruster, lost sonar pings and a camera blackout at once.

``odin_mj.tasks.faults.Faults`` describes the faults; every front door takes it as ``faults=``:
``run_mission`` (the mission with its metrics, as here) and ``suite.load`` (the dm_control
environment, shown after). Thrusters count from 0 (``odin-mj mission --fail-thruster 1`` is
``failed_thrusters=(0,)``).

    python examples/fault_scenario.py [--out runs/faults] [--seconds 600] [--short]
"""

import argparse
from pathlib import Path

from odin_mj import suite
from odin_mj.apps.mission import run_mission
from odin_mj.tasks.faults import Faults


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/faults"), help="output folder")
    parser.add_argument("--seconds", type=float, default=600.0, help="mission length (s)")
    parser.add_argument("--short", action="store_true", help="a 10 s mission (a smoke test)")
    args = parser.parse_args()
    seconds = 10.0 if args.short else args.seconds

    # Thruster 0 delivers nothing, 20 % of sonar pings are lost, and the camera loses the
    # target for 20 s from t = 100 s (from t = 2 s, for 5 s, in a short run).
    blackout = (2.0, 5.0) if args.short else (100.0, 20.0)
    faults = Faults(failed_thrusters=(0,), sonar_dropout=0.2, camera_blackout=blackout)

    metrics = run_mission(seconds=seconds, out=args.out, video=False, progress=False, faults=faults)
    print(
        f"mission with {faults}: in view {metrics['target_visible_fraction']:.0%}, "
        f"collisions {metrics['collisions']}, min clearance {metrics['min_clearance_m']:.2f} m"
    )

    env = suite.load("odin", "follow", task_kwargs={"random": 0, "time_limit": 3}, faults=faults)
    policy = suite.BehaviorController()
    time_step = env.reset()
    while not time_step.last():
        time_step = env.step(policy(time_step))
    print("dm_control with the same faults: a 3 s episode ran")


if __name__ == "__main__":
    main()
