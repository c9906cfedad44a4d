#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run the default test suite (slow checks excluded, see
# pyproject.toml). Exit status is pytest's, except that "no tests collected" (5) is a failure
# with a message rather than a silent pass.
set -uo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh || exit 1
export MUJOCO_GL=${MUJOCO_GL:-egl}
.venv/bin/python -m pytest -q "$@"
rc=$?
if [ $rc -eq 5 ]; then
  echo "run_tests: pytest collected no tests" >&2
  exit 1
fi
exit $rc
