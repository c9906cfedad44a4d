#!/usr/bin/env bash
# The coordination benchmark on the README's reporting set: 30 random paths of
# path-seed 2026 (never tuned on; path-seed 1 is the tuning set) x 3 seeds x 600 s, every
# coordinator, camera in the loop; then the 30 paths with each fault and a 0.1 m/s current
# (FAULT_SEEDS seeds each, default 1). Writes renders/benchmark/ (tables, JSON, plots). About
# 10 minutes for the first run on 2 cores and 3 for each fault; FAULTS=0 skips them.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL=${MUJOCO_GL:-egl}
bin=.venv/bin/odin-mj
runs=runs/benchmark
coordinators=hybrid,hybrid-paper,subsumption,schema
common=(--paths random:30 --path-seed 2026 --seeds 3 --seconds 600 --workers 2 --no-progress)
mkdir -p renders/benchmark
save() {  # save NAME: the small outputs of runs/benchmark/NAME into renders/benchmark/NAME*
  cp "$runs/$1/benchmark.md" "renders/benchmark/$1.md"
  cp "$runs/$1/benchmark.json" "renders/benchmark/$1.json"
  cp "$runs/$1/benchmark.png" "renders/benchmark/$1.png"
}
$bin benchmark "${common[@]}" --coordinators "$coordinators" --out "$runs/reporting"
save reporting
cp "$runs/reporting/paths.png" renders/benchmark/reporting-paths.png 2>/dev/null || true
faults=(--paths random:30 --path-seed 2026 --seeds "${FAULT_SEEDS:-1}" --seconds 600 --workers 2 --no-progress)
if [ "${FAULTS:-1}" != 0 ]; then
  $bin benchmark "${faults[@]}" --coordinators "$coordinators" --fail-thruster 1 --out "$runs/fault-thruster"
  save fault-thruster
  $bin benchmark "${faults[@]}" --coordinators "$coordinators" --sonar-dropout 0.2 --out "$runs/fault-dropout"
  save fault-dropout
  $bin benchmark "${faults[@]}" --coordinators "$coordinators" --lose-target 100 --out "$runs/fault-blackout"
  save fault-blackout
  $bin benchmark "${faults[@]}" --coordinators "$coordinators" --current 0.1,0,0 --out "$runs/current-0.1"
  save current-0.1
fi
