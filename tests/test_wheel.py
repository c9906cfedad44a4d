"""The wheel works: built from the checkout and installed (not editable) into a fresh venv, it
carries the MJCF models, weights and paths, and runs the mission from a folder outside the
checkout.

The default test gives the fresh venv the project venv's dependencies through a ``.pth`` file
(plain path lines, so the checkout's editable finder there is never run) and installs the wheel
with ``--no-deps``; the slow one installs everything from the registry into a clean venv.
"""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
#: Folders the wheel is built from; every regular file at the top of the checkout comes too
#: (pyproject.toml, setup.py, README.md, ...).
SOURCE_DIRS = ("odin_mj", "models")
PIP = (sys.executable, "-m", "pip")

# Run inside the installed venv: where odin_mj and its files are.
PROBE = """
import json, sys
from importlib import metadata
import odin_mj
from odin_mj.sim import names
dist = metadata.distribution("odin-mj")
print(json.dumps({
    "odin_mj": odin_mj.__file__,
    "models_dir": str(names.MODELS_DIR),
    "dist_files": sorted(str(f) for f in dist.files),
    "direct_url": dist.read_text("direct_url.json"),
    "editable_finders": [m for m in sys.modules if m.startswith("__editable__")],
}))
"""


def _copy_sources(dest: Path) -> Path:
    """A snapshot of what the build needs, so that the build writes nothing into the checkout."""
    dest.mkdir()
    for entry in REPO.iterdir():
        if entry.is_file():
            shutil.copy2(entry, dest / entry.name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in SOURCE_DIRS:
        shutil.copytree(REPO / name, dest / name, ignore=ignore)
    return dest


def _shipped(src: Path) -> list[str]:
    """Wheel paths of the data files the wheel must carry, from the source snapshot."""
    files = [f"odin_mj/models/{n}" for n in ("odin.xml", "pool.xml")]
    files += [f"odin_mj/data/paths/{p.name}" for p in (src / "odin_mj/data/paths").glob("*.csv")]
    files += [
        p.relative_to(src).as_posix()
        for p in (src / "odin_mj/weights").rglob("*")
        if p.is_file() and "__pycache__" not in p.parts
    ]
    assert any(f.startswith("odin_mj/weights/") for f in files), "no weights in the checkout"
    return sorted(files)


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> tuple[Path, list[str]]:
    """(the wheel, the data files it must carry), built once for this module."""
    root = tmp_path_factory.mktemp("wheel")
    src = _copy_sources(root / "src")
    subprocess.run(
        [*PIP, "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", str(root), str(src)],
        check=True,
        cwd=root,
    )
    (wheel,) = root.glob("odin_mj-*.whl")
    return wheel, _shipped(src)


def _fresh_venv(path: Path) -> tuple[Path, Path]:
    """(python, site-packages) of a new venv without pip (the project venv's pip installs)."""
    venv.EnvBuilder(with_pip=False).create(path)
    python = path / ("Scripts/python.exe" if os.name == "nt" else "bin/python")
    purelib = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    return python, Path(purelib)


def _env(venv_dir: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["VIRTUAL_ENV"] = str(venv_dir)
    env["PATH"] = os.pathsep.join([str(venv_dir / "bin"), env["PATH"]])
    return env


def _check_install(python: Path, purelib: Path, shipped: list[str], outside: Path) -> None:
    """The venv's odin_mj is the wheel's, in its site-packages, with all its data files."""
    env = _env(python.parent.parent)
    probe = subprocess.run(
        [str(python), "-c", PROBE], check=True, capture_output=True, text=True, cwd=outside, env=env
    )
    info = json.loads(probe.stdout)
    package = purelib / "odin_mj"
    assert Path(info["odin_mj"]).resolve() == (package / "__init__.py").resolve(), info
    assert not info["editable_finders"], info["editable_finders"]
    assert Path(info["models_dir"]).resolve() == (package / "models").resolve(), info
    direct_url = json.loads(info["direct_url"] or "{}")
    assert not direct_url.get("dir_info", {}).get("editable"), direct_url
    missing = sorted(set(shipped) - set(info["dist_files"]))
    assert not missing, f"installed odin-mj lacks {missing}"
    for rel in shipped:
        assert (purelib / rel).is_file(), rel


def _run_mission(venv_dir: Path, tmp: Path, outside: Path) -> dict:
    """`odin-mj mission` from a folder outside the checkout; returns its metrics.json."""
    exe = venv_dir / ("Scripts/odin-mj.exe" if os.name == "nt" else "bin/odin-mj")
    out = tmp / "m"
    proc = subprocess.run(
        [str(exe), "mission", "--seconds", "5", "--no-video", "--out", str(out)],
        cwd=outside,
        env=_env(venv_dir),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert (out / "metrics.json").is_file(), proc.stdout[-3000:]
    return json.loads((out / "metrics.json").read_text())


def test_wheel_carries_models_weights_and_paths(built):
    wheel, shipped = built
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
    assert not sorted(set(shipped) - names), sorted(set(shipped) - names)
    for sub in ("sim", "perception", "behavior", "tasks", "apps"):
        assert f"odin_mj/{sub}/__init__.py" in names, sub
    assert not [n for n in names if n.startswith(("models/", "tests/", "training/"))]
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]


def test_wheel_installed_runs_mission_outside_checkout(built, tmp_path):
    """Non-editable install into a fresh venv that sees the project venv's dependencies."""
    wheel, shipped = built
    venv_dir = tmp_path / "venv"
    python, purelib = _fresh_venv(venv_dir)
    # The wheel goes in before the .pth exists: pip must not see (and never touch) the
    # checkout's editable odin-mj in the project venv.
    subprocess.run(
        [*PIP, "--python", str(python), "install", "-q", "--no-deps", str(wheel)], check=True
    )
    deps = [p for p in site.getsitepackages() if Path(p).resolve() != purelib.resolve()]
    # Plain path lines: appended after the venv's own site-packages, and .pth files there (the
    # checkout's __editable__ finder) are not run.
    (purelib / "_odin_mj_test_deps.pth").write_text("".join(f"{p}\n" for p in deps))
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    _check_install(python, purelib, shipped, outside)
    metrics = _run_mission(venv_dir, tmp_path, outside)
    assert metrics["seconds"] == 5.0


@pytest.mark.slow
def test_wheel_clean_install_from_registry(built, tmp_path):
    """A clean venv: the CPU torch first (so pip never picks a CUDA build), then the wheel
    with all its dependencies from the registry."""
    wheel, shipped = built
    venv_dir = tmp_path / "venv"
    python, purelib = _fresh_venv(venv_dir)
    install = [*PIP, "--python", str(python), "install", "-q"]
    subprocess.run([*install, os.environ.get("ODIN_MJ_TORCH", "torch==2.13.0")], check=True)
    subprocess.run([*install, str(wheel)], check=True)
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    _check_install(python, purelib, shipped, outside)
    metrics = _run_mission(venv_dir, tmp_path, outside)
    assert metrics["seconds"] == 5.0
