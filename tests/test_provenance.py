"""Every output says where it came from (odin_mj.apps.provenance): the package, the commit, the
libraries, the command, the seed and the spec; and the bitwise comparison ignores all of it."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import bitwise_ab  # training/bitwise_ab.py (tests/conftest.py puts training/ on sys.path)
import mujoco
import numpy as np
import pytest

import odin_mj
from odin_mj.apps import provenance as prov
from odin_mj.apps.benchmark import run_benchmark
from odin_mj.apps.mission import run_mission
from odin_mj.apps.trial import TrainConfig
from odin_mj.cli import main

ROOT = Path(__file__).resolve().parents[1]
KEYS = {
    "odin_mj",
    "commit",
    "dirty",
    "mujoco",
    "dm_control",
    "numpy",
    "python",
    "interface",
    "command",
    "seed",
    "fingerprint",
}
HEX40 = re.compile(r"[0-9a-f]{40}")


def _is_checkout() -> bool:
    try:
        top = subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "--show-toplevel"],
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return False
    return top.returncode == 0 and Path(top.stdout.strip()).resolve() == ROOT


def _check(record: dict, seed: int | None = None, fingerprint: str | None = None) -> None:
    assert set(record) == KEYS
    assert record["odin_mj"] == prov.package_version()
    assert record["mujoco"] == mujoco.__version__ and record["numpy"] == np.__version__
    assert record["python"] == "{}.{}.{}".format(*sys.version_info[:3])
    assert record["seed"] == seed and record["fingerprint"] == fingerprint
    if _is_checkout():
        assert HEX40.fullmatch(record["commit"]) and isinstance(record["dirty"], bool)


@pytest.mark.skipif(not _is_checkout(), reason="the package does not run from a git checkout")
def test_the_commit_is_this_checkouts_head():
    head = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True, check=True
    ).stdout.strip()
    record = prov.provenance()
    assert HEX40.fullmatch(record["commit"]) and record["commit"] == head


def test_a_package_outside_its_own_checkout_has_no_commit(tmp_path, monkeypatch):
    # An installed wheel inside some other repository's folder (a venv in a project): that
    # repository's HEAD is not the package's commit.
    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    package = tmp_path / "venv" / "site-packages" / "odin_mj"
    package.mkdir(parents=True)
    real = odin_mj.__file__
    monkeypatch.setattr(odin_mj, "__file__", str(package / "__init__.py"))
    assert prov.git_commit() == {"commit": None, "dirty": None}
    # And no git at all: still no failure.
    monkeypatch.setattr(odin_mj, "__file__", real)
    monkeypatch.setenv("PATH", str(tmp_path / "no-bin"))
    assert prov.git_commit() == {"commit": None, "dirty": None}


def test_the_command_says_how_the_process_was_started():
    cli = prov.process_command(["/somewhere/bin/odin-mj", "mission", "--out", "a b"])
    assert cli == {"interface": "cli", "command": "odin-mj mission --out 'a b'"}
    module = str(Path(odin_mj.__file__).parent / "cli" / "__main__.py")
    assert prov.process_command([module, "bench", "--quick"]) == {
        "interface": "cli",
        "command": "python -m odin_mj.cli bench --quick",
    }
    script = prov.process_command(["training/bitwise_ab.py", "--trees", "a", "b"])
    assert script == {"interface": "python API", "command": "training/bitwise_ab.py --trees a b"}
    assert prov.process_command(["-c"])["command"] == "python -c"


def test_metrics_json_carries_the_provenance(tmp_path):
    metrics = run_mission(5.0, seed=2, out=tmp_path, video=False, progress=False)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    _check(saved["provenance"], seed=2)
    assert saved == json.loads(json.dumps(metrics))


def test_convergence_json_carries_the_provenance_and_the_spec_fingerprint(tmp_path):
    args = ["train", "target-following", "--trials", "1", "--episodes", "1"]
    args += ["--iterations", "5", "--seed", "7", "--workers", "1", "--out", str(tmp_path)]
    assert main(args) == 0
    conv = json.loads((tmp_path / "convergence.json").read_text())
    spec = json.loads((tmp_path / "spec.json").read_text())
    _check(conv["provenance"], seed=7, fingerprint=spec["fingerprint"])
    spec_cfg = TrainConfig("target-following", seed=7, trials=1, episodes=1, iterations=5)
    assert spec["fingerprint"] == spec_cfg.fingerprint


def test_benchmark_json_and_table_carry_the_provenance(tmp_path):
    out = tmp_path / "bm"
    result = run_benchmark(["default"], ["hybrid"], seconds=2.0, workers=1, out=out, progress=False)
    saved = json.loads((out / "benchmark.json").read_text())
    _check(saved["provenance"])
    assert saved["provenance"] == result["provenance"]
    text = (out / "benchmark.md").read_text()
    last = text.rstrip("\n").splitlines()[-1]
    assert last == prov.footer(saved["provenance"])
    assert last.startswith(prov.FOOTER_PREFIX) and "MuJoCo" in last


def test_the_bitwise_comparison_ignores_the_provenance(tmp_path):
    a, b, old = tmp_path / "a", tmp_path / "b", tmp_path / "old"
    table = "# T\n\n| x |\n|---|\n| 1 |\n"
    records = [prov.provenance(seed=1), {**prov.provenance(seed=1), "commit": "f" * 40}]
    for root, record in zip((a, b), records, strict=True):
        root.mkdir()
        (root / "m.json").write_text(json.dumps({"r": 1.0, "provenance": record}))
        (root / "t.md").write_text(f"{table}\n{prov.footer(record)}\n")
    old.mkdir()
    (old / "m.json").write_text(json.dumps({"r": 1.0}))
    (old / "t.md").write_text(table)
    assert bitwise_ab.compare(a, b) == {"same": ["m.json", "t.md"], "differ": [], "missing": []}
    against_old = bitwise_ab.compare(old, b)
    assert against_old["same"] == ["m.json", "t.md"]
    assert against_old["format_changes"]["added"] == ["provenance"]
    # The results themselves still count.
    (b / "t.md").write_text(f"{table.replace('1 |', '2 |')}\n{prov.footer(records[1])}\n")
    assert bitwise_ab.compare(a, b)["differ"] == ["t.md"]
