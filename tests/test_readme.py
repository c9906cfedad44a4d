"""The README is a guide that stays true: short prose, code that runs, links that resolve.

Prose words are counted as the whitespace-separated words of the lines outside fenced code
blocks and outside table rows (lines that start with ``|``); headings and link targets count.
Every ```python block runs in a subprocess (the README keeps them a few seconds long), every
command of a ```bash/```sh block runs in the short form ``SHORT`` maps it to, and a command the
test does not know fails it, so that a new command cannot go in untested. The two set-up
commands (``SETUP``) are not run here (CI runs them); they must exist and be executable
scripts. Every `odin-mj` command is in the command table once, with an example that its parser
accepts.
"""

from __future__ import annotations

import os
import re
import shlex
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from odin_mj.cli import COMMANDS, build_parser

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
MAX_PROSE_WORDS = 1000
#: Seconds one README code block may take (each is a few seconds on a 2-core machine).
TIMEOUT_S = 240

#: The Quick start's two commands: the main job and the test suite, run by CI itself.
SETUP = ("bash scripts/run_main.sh", "bash scripts/run_tests.sh")

#: Each other shell command of the README -> the command the test runs for it ({tmp}: a
#: temporary folder; {python}: this interpreter). Long runs are cut to a few simulated
#: seconds; the viewer needs a display, so its model is loaded and the viewer module imported.
SHORT = {
    "bash scripts/run_main.sh --seconds 60 --no-video --out runs/short": (
        "bash scripts/run_main.sh --seconds 5 --no-video --out {tmp}/short"
    ),
    ".venv/bin/python -m mujoco.viewer --mjcf models/pool.xml": (
        '{python} -c "import mujoco, mujoco.viewer; '
        "mujoco.MjModel.from_xml_path('models/pool.xml')\""
    ),
}


def _text() -> str:
    return README.read_text(encoding="utf-8")


def fenced_blocks(text: str) -> list[tuple[str, str]]:
    """(language, body) of every fenced code block."""
    return re.findall(r"^```(\w*)\n(.*?)^```", text, flags=re.M | re.S)


def prose_words(text: str) -> int:
    """Words outside fenced code blocks and table rows."""
    words, fenced = 0, False
    for line in text.splitlines():
        if line.startswith("```"):
            fenced = not fenced
            continue
        if fenced or line.lstrip().startswith("|"):
            continue
        words += len(line.split())
    return words


def shell_commands(text: str) -> list[str]:
    """The commands of the ```bash and ```sh blocks, comments dropped."""
    commands = []
    for lang, body in fenced_blocks(text):
        if lang in ("bash", "sh"):
            for line in body.splitlines():
                command = line.split(" #", 1)[0].strip()
                if command and not command.startswith("#"):
                    commands.append(command)
    return commands


def test_prose_is_at_most_1000_words() -> None:
    words = prose_words(_text())
    print(f"README prose: {words} words")
    assert 200 < words <= MAX_PROSE_WORDS, words


def test_counting_leaves_out_code_and_tables() -> None:
    text = "one two\n```bash\nthree four five\n```\n| six | seven |\neight\n"
    assert prose_words(text) == 3


@pytest.mark.parametrize(
    "code", [body for lang, body in fenced_blocks(_text()) if lang == "python"]
)
def test_python_blocks_run(code: str, tmp_path: Path) -> None:
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    result = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )
    assert result.returncode == 0, result.stderr[-2000:]


def test_every_shell_command_is_known() -> None:
    unknown = [c for c in shell_commands(_text()) if c not in SETUP and c not in SHORT]
    assert not unknown, f"README commands this test does not know (add them to SHORT): {unknown}"
    stale = [c for c in SHORT if c not in shell_commands(_text())]
    assert not stale, f"SHORT maps commands the README no longer has: {stale}"


def test_setup_commands_exist_and_are_executable() -> None:
    commands = shell_commands(_text())
    for command in SETUP:
        assert command in commands, command
        script = ROOT / shlex.split(command)[1]
        assert script.is_file(), script
        assert script.stat().st_mode & stat.S_IXUSR, f"{script} is not executable"
        assert script.read_text().startswith("#!/usr/bin/env bash"), script


@pytest.mark.parametrize("command", sorted(SHORT))
def test_shell_commands_run_in_short_form(command: str, tmp_path: Path) -> None:
    short = SHORT[command].format(tmp=tmp_path, python=shlex.quote(sys.executable))
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    result = subprocess.run(
        short, shell=True, cwd=ROOT, env=env, capture_output=True, text=True, timeout=TIMEOUT_S
    )
    assert result.returncode == 0, (short, result.stderr[-2000:])


def command_table() -> dict[str, list[str]]:
    """`odin-mj NAME` -> the examples in its row of the command table."""
    rows: dict[str, list[str]] = {}
    for line in _text().splitlines():
        match = re.match(r"\| `odin-mj (\w+)` \|", line)
        if match:
            name = match.group(1)
            assert name not in rows, f"odin-mj {name} has two rows"
            rows[name] = re.findall(r"`(odin-mj [^`]+)`", line.split("|")[3])
    return rows


def test_command_table_has_every_command_once_with_a_parsed_example() -> None:
    rows = command_table()
    assert sorted(rows) == sorted(COMMANDS)
    for name, examples in rows.items():
        assert examples, f"odin-mj {name}: no example"
        for example in examples:
            argv = shlex.split(example)[1:]
            assert argv[0] == name, example
            build_parser(only=(name,)).parse_args(argv)  # SystemExit on an unknown option


def test_every_linked_path_exists() -> None:
    targets = re.findall(r"\]\(([^)\s]+)\)", _text())
    local = [t.split("#", 1)[0] for t in targets if not re.match(r"[a-z]+://", t)]
    assert local
    missing = [t for t in local if t and not (ROOT / t).exists()]
    assert not missing, missing


def test_bibtex_names_the_paper() -> None:
    bibtex = [body for lang, body in fenced_blocks(_text()) if lang == "bibtex"]
    assert len(bibtex) == 1
    assert bibtex[0].startswith("@inproceedings{carreras2001hybrid,")
    for field in ("author", "title", "booktitle", "year"):
        assert re.search(rf"^\s*{field}\s*=", bibtex[0], flags=re.M), field
