#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run the main job: the target-following mission on the shipped
# learned weights, writing its metrics, figures and MP4 into runs/mission (or the --out you
# pass). Extra arguments go to `odin-mj mission`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL=${MUJOCO_GL:-egl}
exec .venv/bin/odin-mj mission --out runs/mission "$@"
