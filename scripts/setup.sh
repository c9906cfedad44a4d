#!/usr/bin/env bash
# Create .venv (if needed) and install odin-mj with its test tools. Idempotent and quick when
# nothing changed. torch: if the venv has none, install ODIN_MJ_TORCH (default torch==2.13.0,
# the CPU wheel on the project's machines); set ODIN_MJ_TORCH=torch, or install your own torch
# into .venv first, to choose another build.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
  .venv/bin/python -m pip install -q --upgrade pip
fi
if ! .venv/bin/python -c "import torch" 2>/dev/null; then
  .venv/bin/python -m pip install -q "${ODIN_MJ_TORCH:-torch==2.13.0}"
fi
stamp=.venv/.odin-mj-installed
want=$(sha1sum pyproject.toml | cut -d' ' -f1)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  .venv/bin/python -m pip install -q -e ".[test]"
  echo "$want" > "$stamp"
fi
