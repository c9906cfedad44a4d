#!/usr/bin/env bash
# The re-measurement of everything that stands on the plant (docs/physics.md), in one
# folder: the physics, control and current tests with their printed margins, every shipped path
# with every coordinator, the three faults, the mission in currents (0.05 and 0.1 m/s, across
# and along the path, each coordinator), a random current, the realistic sensors, and bench.
# Usage: bash scripts/physics_measurements.sh OUT   (about 12 minutes on 2 cores)
# Then: python scripts/physics_summary.py before_after BEFORE OUT renders/physics/before_after
#       python scripts/physics_summary.py currents OUT renders/physics/currents
# "before" is this script's output on the commit before the plant changes (docs/physics.md).
set -u
out=${1:?usage: physics_measurements.sh OUT}
cd "$(dirname "$0")/.."
mkdir -p "$out"
export MUJOCO_GL=${MUJOCO_GL:-egl}
py=${PYTHON:-.venv/bin/python}
git rev-parse HEAD > "$out/commit.txt" 2>/dev/null || true
run() {
  name=$1
  shift
  nice -n 10 "$py" -m odin_mj.cli mission --no-video "$@" --out "$out/$name" \
    > "$out/$name.txt" 2>&1
}
nice -n 10 "$py" -m pytest -q -p no:cacheprovider -s tests/test_physics.py tests/test_control.py \
  tests/test_current.py > "$out/tests_physics_control.txt" 2>&1
# Two missions at a time: the machine has two cores.
for path in default holdout walls walls-holdout; do
  for coord in hybrid subsumption schema; do
    run "mission-$path-$coord" --target-path "$path" --coordinator "$coord" &
  done
  wait
done
run fault-thruster --fail-thruster 1 &
run fault-dropout --sonar-dropout 0.2 &
run fault-lost --lose-target 100 &
wait
for coord in hybrid subsumption schema; do
  # x is across ODIN's heading (toward the right wall), y along it (toward the front wall).
  run "current-across-0.05-$coord" --coordinator "$coord" --current 0.05,0,0 &
  run "current-across-0.1-$coord" --coordinator "$coord" --current 0.1,0,0 &
  wait
  run "current-along-0.05-$coord" --coordinator "$coord" --current 0,0.05,0 &
  run "current-along-0.1-$coord" --coordinator "$coord" --current 0,0.1,0 &
  wait
  run "current-random-0.05-$coord" --coordinator "$coord" --current-random 0.05 &
  run "realistic-$coord" --coordinator "$coord" --realistic-sensors &
  wait
done
nice -n 10 "$py" -m odin_mj.cli bench --json > "$out/bench.json" 2> "$out/bench.err"
echo done > "$out/DONE"
