"""Every script in examples/ runs (with --short, in a temporary folder, in its own process), so
that none rots, and examples/README.md lists each of them."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))
#: Seconds one example may take with --short (each takes a few to about 30 on 2 cores).
TIMEOUT_S = 240


def test_there_are_examples_and_the_readme_lists_each() -> None:
    assert len(EXAMPLES) >= 5
    listed = set(re.findall(r"\]\((\w+\.py)\)", (ROOT / "examples" / "README.md").read_text()))
    assert listed == {p.name for p in EXAMPLES}


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs_short(script: Path, tmp_path: Path) -> None:
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    result = subprocess.run(
        [sys.executable, str(script), "--short"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.strip().splitlines()[-1], "an example ends by printing what it did"


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_has_a_short_flag_and_a_docstring(script: Path) -> None:
    text = script.read_text()
    assert text.startswith('"""'), f"{script.name}: no docstring saying what it shows"
    assert '"--short"' in text, f"{script.name}: no --short flag"
