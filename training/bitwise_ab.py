"""Whether a change is bitwise-neutral: the same short runs in two checkouts, outputs compared.

    git worktree add ../odin-old <commit>
    .venv/bin/python training/bitwise_ab.py --trees ../odin-old .

Each checkout runs, with itself first on ``sys.path``: target following x (one trial, 2 x 300
iterations, camera in the loop), obstacle avoidance y (300 iterations, group saturation), a
60 s mission with a random current, a failed thruster, realistic sensors and group saturation,
a 40 s schema mission, a half-hour soak (random set-points and faults; it reaches the surface),
the benchmark on its default paths (every coordinator, 100 s missions), and seeded rollouts of
every dm_control suite task and every Gymnasium environment (``ROLLOUTS``: a fixed action
sequence through the public ``suite.load`` and ``gymnasium.make``, observations and rewards
written as JSON).

Every JSON file they write is compared with its timing fields dropped (wall times, real-time
factors, memory; a Markdown table's wall-time caption), a weights file (``.ckpt``) member by
member (its ``header.json`` as JSON, every array byte for byte), every other file byte for byte
(the figures' PNGs aside); where each output came from (its "provenance" key and a Markdown
table's provenance line) is not compared. Listed format changes are not differences but are
printed: a key that B has and A lacks (new fields, such as provenance), and a key of
``REMOVED_KEYS`` that A has and B lacks (fields a change deleted on purpose, e.g. learner
switches). Prints one JSON object (the files that differ or are missing, and the format
changes) and exits 1 if any file differs. A speed change that is meant to leave the numbers
alone should pass this before its speed is measured (training/speed_ab.py).
"""

from __future__ import annotations

import argparse
import io
import json
import os
import re
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

#: The runs, as `odin-mj` arguments; "{out}" is the run's output folder.
RUNS = {
    "tf": "train target-following --dof x --trials 1 --episodes 2 --iterations 300 --seed 3 "
    "--workers 1 --out {out}",
    "oa": "train obstacle-avoidance --dof y --trials 1 --episodes 1 --iterations 300 --seed 4 "
    "--workers 1 --thrust-saturation group --out {out}",
    "m1": "mission --seconds 60 --no-video --current-random 0.05 --fail-thruster 3 "
    "--thrust-saturation group --realistic-sensors --seed 5 --out {out}",
    "m2": "mission --seconds 40 --no-video --coordinator schema --out {out}",
}
SOAK = "soak --hours 0.5 --seed 2 --json --no-progress"
#: The benchmark on its default paths, every default coordinator, short missions.
BENCHMARK = "benchmark --seconds 100 --workers 1 --no-progress --out {out}"

#: Seeded rollouts through the public front doors, run as ``python -c`` in each tree: every
#: suite task (12 periods of seeded random actions from a seeded start) and every Gymnasium
#: environment (two seeded resets, 6 periods of seeded random actions after each); JSON on
#: stdout, an image observation as its SHA-256.
ROLLOUTS = r"""
import hashlib, json, sys
import numpy as np
import gymnasium
from odin_mj import suite
import odin_mj.tasks.gymnasium_env  # noqa: F401 (registers the ids)

def arr(x):
    if isinstance(x, dict):  # a Dict observation
        return {k: arr(v) for k, v in sorted(x.items())}
    a = np.asarray(x)
    if a.dtype == np.uint8:  # an image: its digest, not 57 600 numbers
        return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()
    return a.astype(float).ravel().tolist()

out = {}
for domain, task in suite.ALL_TASKS:
    env = suite.load(domain, task, task_kwargs={"random": 7})
    spec = env.action_spec()
    rng = np.random.default_rng(11)
    ts = env.reset()
    rows = [{k: arr(v) for k, v in ts.observation.items()}]
    for i in range(12):
        a = rng.uniform(spec.minimum, spec.maximum, spec.shape)
        ts = env.step(a)
        rows.append({"reward": float(ts.reward), "discount": float(ts.discount),
                     **{k: arr(v) for k, v in ts.observation.items()}})
    out[f"suite/{domain}/{task}"] = rows
    env.close()
for env_id in sorted(i for i in gymnasium.registry if i.startswith("odin_mj/")):
    env = gymnasium.make(env_id)
    rows = []
    for seed in (3, 4):
        obs, info = env.reset(seed=seed)
        env.action_space.seed(seed)
        rows.append({"obs": arr(obs)})
        for i in range(6):
            obs, r, term, trunc, info = env.step(env.action_space.sample())
            rows.append({"obs": arr(obs), "reward": float(r), "terminated": bool(term),
                         "truncated": bool(trunc)})
    out[f"gymnasium/{env_id}"] = rows
    env.close()
json.dump(out, sys.stdout)
"""

#: Keys whose values are times or memory of the run, not its results.
TIMING_KEYS = {"wall_time_s", "realtime_factor", "peak_rss_mb", "rss_start_mb", "rss_end_mb"}

#: Keys a change removed on purpose (A has them, B does not): listed, not differences. The
#: learning core's switches that no shipped preset, weights file or documented result used
#: were deleted from ``NQLConfig`` (they appear in every resolved learner configuration).
REMOVED_KEYS: frozenset[str] = frozenset(
    {
        "hidden_activation",
        "init_range",
        "init_q",
        "q_scale",
        "replay_replace",
        "target_tau",
        "double_q",
        "td_clip",
        "bootstrap",
        "weight_decay",
        "output_bias_rate",
        "recycle_slope",
        "recycle_max_q_spread",
    }
)
#: A table's wall-time caption (the benchmark's "N missions, W workers, wall time T s.").
WALL_TIME = re.compile(rb"wall time [0-9.]+ s")
#: Where an output came from (odin_mj.apps.provenance: the commit, the versions, the command):
#: the top-level JSON key, skipped when both trees write it (a tree that adds it lists it as a
#: format change), and a Markdown table's last line, dropped with the blank line before it.
PROVENANCE_KEY = "provenance"
PROVENANCE_FOOTER = re.compile(rb"\n\nProvenance: [^\n]*\n?\Z")


def _without_timing(obj: object) -> object:
    if isinstance(obj, dict):
        return {k: _without_timing(v) for k, v in obj.items() if k not in TIMING_KEYS}
    if isinstance(obj, list):
        return [_without_timing(v) for v in obj]
    return obj


def _same_json(
    a: object,
    b: object,
    where: str,
    changes: dict[str, set[str]],
    roots: tuple[str, str] = ("", ""),
) -> bool:
    """Whether ``a`` and ``b`` hold the same results: timing keys dropped, a key only ``b`` has
    (added) or a ``REMOVED_KEYS`` key only ``a`` has recorded in ``changes`` instead. A string
    that names a file under its tree's output folder (``roots``) is compared relative to it."""
    if isinstance(a, dict) and isinstance(b, dict):
        same = True
        for k in a.keys() | b.keys():
            if k in TIMING_KEYS or (k == PROVENANCE_KEY and not where and k in a and k in b):
                continue
            if k not in a:
                changes["added"].add(f"{where}{k}")
            elif k not in b:
                if k in REMOVED_KEYS:
                    changes["removed"].add(f"{where}{k}")
                else:
                    same = False
            elif not _same_json(a[k], b[k], f"{where}{k}.", changes, roots):
                same = False
        return same
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(
            _same_json(x, y, f"{where}[]." if where else "[].", changes, roots)
            for x, y in zip(a, b, strict=True)
        )
    if isinstance(a, str) and isinstance(b, str) and all(roots):
        return a.replace(roots[0], "<out>") == b.replace(roots[1], "<out>")
    if isinstance(a, float) and isinstance(b, float) and a != a and b != b:
        return True  # NaN (a metric with no sample) in both
    return type(a) is type(b) and a == b


def _checkpoint_members(data: bytes) -> dict[str, bytes] | None:
    """A weights file's archive members (after its magic and checksum lines), or None if the
    bytes are not one."""
    start = data.find(b"PK\x03\x04")
    if start < 0:
        return None
    try:
        with zipfile.ZipFile(io.BytesIO(data[start:])) as z:
            return {n: z.read(n) for n in z.namelist()}
    except zipfile.BadZipFile:
        return None


def _same_file(
    f: Path, g: Path, changes: dict[str, set[str]], roots: tuple[str, str] = ("", "")
) -> bool:
    if f.suffix == ".json":
        return _same_json(json.loads(f.read_text()), json.loads(g.read_text()), "", changes, roots)
    a, b = f.read_bytes(), g.read_bytes()
    if f.suffix == ".md":
        a, b = (PROVENANCE_FOOTER.sub(b"\n", WALL_TIME.sub(b"wall time <t> s", x)) for x in (a, b))
    if f.suffix == ".ckpt" and a != b:
        ma, mb = _checkpoint_members(a), _checkpoint_members(b)
        if ma is None or mb is None or ma.keys() != mb.keys():
            return False
        return all(
            _same_json(json.loads(ma[n]), json.loads(mb[n]), "", changes)
            if n.endswith(".json")
            else ma[n] == mb[n]
            for n in ma
        )
    return a == b


def compare(a: Path, b: Path) -> dict:
    """Files under `a` against the same paths under `b`: {"same": [...], "differ": [...],
    "missing": [...]} (relative paths), and "format_changes" ({"added": [...], "removed":
    [...]}: dotted key paths, see the module docstring) when there are any."""
    result: dict[str, list[str]] = {"same": [], "differ": [], "missing": []}
    changes: dict[str, set[str]] = {"added": set(), "removed": set()}
    for f in sorted(p for p in a.rglob("*") if p.is_file() and p.suffix != ".png"):
        rel = str(f.relative_to(a))
        g = b / rel
        if not g.is_file():
            result["missing"].append(rel)
            continue
        same = _same_file(f, g, changes, (str(a), str(b)))
        result["same" if same else "differ"].append(rel)
    if changes["added"] or changes["removed"]:
        result["format_changes"] = {k: sorted(v) for k, v in changes.items()}
    return result


def run_tree(tree: Path, out: Path) -> None:
    """Every run of the module docstring with `tree`'s odin_mj, outputs under `out`."""
    env = {**os.environ, "PYTHONPATH": str(tree.resolve()), "MUJOCO_GL": "egl"}
    check = [sys.executable, "-c", "import odin_mj; print(odin_mj.__file__)"]
    module = subprocess.run(check, env=env, cwd=tree, capture_output=True, text=True, check=True)
    if not Path(module.stdout.strip()).resolve().is_relative_to(tree.resolve()):
        raise SystemExit(f"{tree}: odin_mj imports from {module.stdout.strip()}, not the tree")
    # The command line's module: odin_mj.cli, or odin_mj.apps.cli in a tree from before it moved.
    new_cli = (tree / "odin_mj" / "cli" / "__main__.py").is_file()
    cli = [sys.executable, "-m", "odin_mj.cli" if new_cli else "odin_mj.apps.cli"]
    for name, args in RUNS.items():
        cmd = cli + args.format(out=out / name).split()
        subprocess.run(cmd, env=env, cwd=tree, check=True, capture_output=True)
    soak = subprocess.run(
        cli + SOAK.split(), env=env, cwd=tree, check=True, capture_output=True, text=True
    )
    (out / "soak.json").write_text(soak.stdout)
    subprocess.run(
        cli + BENCHMARK.format(out=out / "bm").split(),
        env=env,
        cwd=tree,
        check=True,
        capture_output=True,
    )
    rollouts = subprocess.run(
        [sys.executable, "-c", ROLLOUTS],
        env=env,
        cwd=tree,
        check=True,
        capture_output=True,
        text=True,
    )
    (out / "rollouts.json").write_text(rollouts.stdout)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trees", nargs=2, type=Path, required=True, metavar=("A", "B"))
    args = parser.parse_args(argv)
    for tree in args.trees:
        if not (tree / "odin_mj" / "__init__.py").is_file():
            parser.error(f"{tree} is not an odin-mj checkout (no odin_mj/__init__.py)")
    with tempfile.TemporaryDirectory(prefix="odin-mj-bitwise-") as tmp:
        outs = [Path(tmp) / "A", Path(tmp) / "B"]
        for tree, out in zip(args.trees, outs, strict=True):
            out.mkdir()
            run_tree(tree, out)
        result = compare(*outs)
    bad = result["differ"] + result["missing"]
    print(json.dumps({"trees": [str(t) for t in args.trees], **result, "neutral": not bad}))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
