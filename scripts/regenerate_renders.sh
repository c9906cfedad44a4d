#!/usr/bin/env bash
# Regenerate the committed mission, comparison, fault and speed results in renders/ from the
# shipped weights (about 3 minutes on 2 cores). The learning results have their own commands
# (training/README.md). Runs go to runs/renders/ (git-ignored); the small outputs are copied.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL=${MUJOCO_GL:-egl}
bin=.venv/bin/odin-mj
runs=runs/renders
mkdir -p "$runs" renders/mission renders/compare renders/faults

# The main job: the mission on the default path, with its figures and video.
$bin mission --out "$runs/mission"
cp "$runs"/mission/{metrics.json,mission.mp4,fig12_errors.png,fig13_paths3d.png,fig14_top.png,fig15_lateral.png} renders/mission/

# Every coordinator on every shipped path, 3 seeds.
for path in default holdout walls walls-holdout; do
  $bin compare --seeds 3 --target-path "$path" --out "$runs/compare-$path"
  cp "$runs/compare-$path/compare.json" "renders/compare/$path.json"
  cp "$runs/compare-$path/compare.md" "renders/compare/$path.md"
done

# Faults on the default path.
$bin mission --no-video --fail-thruster 1 --out "$runs/fault-thruster"
$bin mission --no-video --sonar-dropout 0.2 --out "$runs/fault-dropout"
$bin mission --no-video --lose-target 100 --out "$runs/fault-lost"
for fault in thruster dropout lost; do
  cp "$runs/fault-$fault/metrics.json" "renders/faults/$fault.json"
done

# Speed, measured in one run.
$bin bench --json > renders/bench.json
