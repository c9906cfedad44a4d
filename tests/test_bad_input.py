"""Every input is checked at the door: each malformed input below ends its command with exit
status 2 and exactly one stderr line `odin-mj <command>: error: ...`, no traceback, nothing
half-written in the output folder, and fast (before any long work).

Each case runs `odin_mj.cli.main` in this process (argparse's own errors arrive as
SystemExit(2)). A case is (id, command, build) where build(tmp_path) makes whatever files the
case needs and returns the arguments; the output folder is tmp_path / "out" unless the case
names another.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from odin_mj.cli import main

#: Seconds a case may take (after the warm-up below has paid for the imports and the first
#: EGL context): the point is that it fails before the long work, which takes minutes.
FAST_S = 2.5

GOOD_CSV = "t,x,y,z\n0,0,2,-4\n60,0,6,-4\n120,0,2,-4\n"


def _csv(text: str | bytes, name: str = "path.csv"):
    def build(tmp: Path) -> Path:
        f = tmp / name
        (f.write_bytes if isinstance(text, bytes) else f.write_text)(text)
        return f

    return build


def _mission_path(make):  # noqa: ANN001, ANN202
    return lambda tmp: ["mission", "--no-video", "--seconds", "5", "--target-path", str(make(tmp))]


def _shipped_weights(tmp: Path) -> tuple[Path, Path, Path]:
    """A copy of the shipped weights folder and its two files (whatever they are called)."""
    from odin_mj.apps import mission

    src = Path(mission.WEIGHTS_DIR)
    dst = tmp / "weights"
    shutil.copytree(src, dst)
    return dst, dst / mission.TARGET_WEIGHTS, dst / mission.OBSTACLE_WEIGHTS


def _weights(damage):  # noqa: ANN001, ANN202
    """Mission args on a copy of the shipped weights after `damage(folder, target, obstacle)`."""

    def build(tmp: Path) -> list[str]:
        folder, target, obstacle = _shipped_weights(tmp)
        damage(folder, target, obstacle)
        return ["mission", "--no-video", "--seconds", "5", "--weights", str(folder)]

    return build


def _truncate(path: Path, keep: float = 0.5) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


def _wrong_shape(folder: Path, target: Path, obstacle: Path) -> None:
    """Target-following weights whose first array has the wrong shape (checksum redone)."""
    try:
        from odin_mj.learning.checkpoint import read_checkpoint, write_checkpoint
    except ImportError:  # the format's module before the npz conversion
        from odin_mj.learning.learner import read_checkpoint, write_checkpoint
    payload = read_checkpoint(target)

    def first_array(node):  # noqa: ANN001, ANN202
        if isinstance(node, dict):
            for key, value in node.items():
                if isinstance(value, np.ndarray) and value.ndim >= 1:
                    return node, key
                found = first_array(value)
                if found:
                    return found
        elif isinstance(node, list):
            for i, value in enumerate(node):
                if isinstance(value, np.ndarray) and value.ndim >= 1:
                    return node, i
                found = first_array(value)
                if found:
                    return found
        return None

    holder, key = first_array(payload["learners"])
    holder[key] = np.zeros(tuple(s + 1 for s in holder[key].shape))
    write_checkpoint(target, payload)


def _convergence(**changes) -> dict:
    conv = {
        "behavior": "target-following",
        "dof": "x",
        "config": {"learner": "sonql-own", "trials": 2},
        "trials": [
            {"seed": 1, "episode_rewards": [100.0, 900.0, 950.0]},
            {"seed": 2, "episode_rewards": [200.0, 910.0, 960.0]},
        ],
    }
    conv.update(changes)
    return conv


def _run_folder(content, trace: str | None = None):  # noqa: ANN001, ANN202
    """`figures --run R --out OUT` on a run folder R holding `content` as convergence.json
    (a dict is written as JSON, str/bytes as they are, None: no file)."""

    def build(tmp: Path) -> list[str]:
        run = tmp / "run"
        run.mkdir()
        f = run / "convergence.json"
        if isinstance(content, dict):
            f.write_text(json.dumps(content))
        elif isinstance(content, bytes):
            f.write_bytes(content)
        elif content is not None:
            f.write_text(content)
        if trace is not None:
            (run / "trials").mkdir()
            (run / "trials" / "trace_00_ep00.json").write_text(trace)
        return ["figures", "--run", str(run), "--out", str(tmp / "out")]

    return build


def _file(tmp: Path) -> Path:
    f = tmp / "a-file"
    f.write_text("not a folder\n")
    return f


def _args(*argv: str):  # noqa: ANN202
    return lambda tmp: list(argv)


def _train(*argv: str):  # noqa: ANN202
    return lambda tmp: ["train", "target-following", "--out", str(tmp / "out"), *argv]


def _learner_set(value: str):  # noqa: ANN202
    return _train("--trials", "1", "--episodes", "1", "--learner-set", value)


M = ("mission", "--no-video")  # the mission options below are checked before the run
CASES = [
    # --- mission: numbers ---------------------------------------------------------------
    ("mission-seconds-nan", "mission", _args(*M, "--seconds", "nan")),
    ("mission-seconds-inf", "mission", _args(*M, "--seconds", "inf")),
    ("mission-seconds-negative", "mission", _args(*M, "--seconds", "-5")),
    ("mission-seconds-zero", "mission", _args(*M, "--seconds", "0")),
    ("mission-seconds-below-one-period", "mission", _args(*M, "--seconds", "0.4")),
    ("mission-seconds-text", "mission", _args(*M, "--seconds", "ten")),
    ("mission-seed-negative", "mission", _args(*M, "--seconds", "5", "--seed", "-1")),
    ("mission-seed-fraction", "mission", _args(*M, "--seconds", "5", "--seed", "1.5")),
    ("mission-lose-target-nan", "mission", _args(*M, "--lose-target", "nan")),
    ("mission-lose-target-negative", "mission", _args(*M, "--lose-target", "-5")),
    ("mission-lose-target-inf", "mission", _args(*M, "--lose-target", "inf")),
    (
        "mission-lose-target-after-run",
        "mission",
        _args(*M, "--seconds", "10", "--lose-target", "50"),
    ),
    ("mission-lose-target-at-end", "mission", _args(*M, "--seconds", "10", "--lose-target", "10")),
    ("mission-sonar-dropout-above-1", "mission", _args(*M, "--sonar-dropout", "1.5")),
    ("mission-sonar-dropout-negative", "mission", _args(*M, "--sonar-dropout", "-0.1")),
    ("mission-sonar-dropout-nan", "mission", _args(*M, "--sonar-dropout", "nan")),
    ("mission-current-two-values", "mission", _args(*M, "--current", "0.1,0")),
    ("mission-current-nan", "mission", _args(*M, "--current", "nan,0,0")),
    ("mission-current-inf", "mission", _args(*M, "--current", "0,inf,0")),
    ("mission-current-text", "mission", _args(*M, "--current", "a,b,c")),
    ("mission-current-too-fast", "mission", _args(*M, "--current", "5,0,0")),
    ("mission-current-random-negative", "mission", _args(*M, "--current-random", "-0.1")),
    ("mission-current-random-nan", "mission", _args(*M, "--current-random", "nan")),
    ("mission-current-random-too-large", "mission", _args(*M, "--current-random", "3")),
    ("train-mission-one-dof", "train", _args("train", "mission", "--dof", "x")),
    ("train-a-designed-behavior", "train", _args("train", "reacquire-target")),
    ("train-mission-bad-path", "train", _args("train", "mission", "--mission-path", "nowhere")),
    (
        "train-mission-random-reporting-seed",
        "train",
        _args("train", "mission", "--mission-path", "random", "--path-seed", "2026"),
    ),
    (
        "train-mission-random-no-seed",
        "train",
        _args("train", "mission", "--mission-path", "random"),
    ),
    (
        "train-mission-random-bad-seed",
        "train",
        _args("train", "mission", "--mission-path", "random", "--path-seed", "x"),
    ),
    (
        "train-mission-random-old-spelling",
        "train",
        _args("train", "mission", "--mission-path", "random:7"),
    ),
    (
        "train-path-seed-without-mission",
        "train",
        _args("train", "target-following", "--path-seed", "7"),
    ),
    (
        "train-mission-cycle-empty-item",
        "train",
        _args("train", "mission", "--mission-path", "default,,train-x"),
    ),
    ("mission-fail-thruster-0", "mission", _args(*M, "--fail-thruster", "0")),
    ("mission-fail-thruster-9", "mission", _args(*M, "--fail-thruster", "9")),
    ("mission-fail-thruster-text", "mission", _args(*M, "--fail-thruster", "one")),
    # --- mission: names ----------------------------------------------------------------
    ("mission-coordinator-unknown", "mission", _args(*M, "--coordinator", "democracy")),
    (
        "mission-path-name-unknown",
        "mission",
        _args(*M, "--seconds", "5", "--target-path", "zigzag"),
    ),
    ("mission-option-unknown", "mission", _args(*M, "--warp", "9")),
    # --- mission: path CSVs ------------------------------------------------------------
    ("path-empty", "mission", _mission_path(_csv(""))),
    ("path-header-only", "mission", _mission_path(_csv("t,x,y,z\n"))),
    ("path-one-row", "mission", _mission_path(_csv("t,x,y,z\n0,0,2,-4\n"))),
    ("path-wrong-header", "mission", _mission_path(_csv("time,x,y,z\n0,0,2,-4\n9,0,2,-4\n"))),
    ("path-three-columns", "mission", _mission_path(_csv("t,x,y,z\n0,0,2\n60,0,6\n"))),
    ("path-non-numeric", "mission", _mission_path(_csv(GOOD_CSV.replace("60,0,6", "60,zero,6")))),
    ("path-nan", "mission", _mission_path(_csv(GOOD_CSV.replace("60,0,6", "60,nan,6")))),
    ("path-inf", "mission", _mission_path(_csv(GOOD_CSV.replace("60,0,6", "60,inf,6")))),
    ("path-time-not-increasing", "mission", _mission_path(_csv(GOOD_CSV.replace("120,", "50,")))),
    ("path-outside-pool", "mission", _mission_path(_csv(GOOD_CSV.replace("60,0,6", "60,0,12")))),
    ("path-above-water", "mission", _mission_path(_csv(GOOD_CSV.replace("60,0,6,-4", "60,0,6,1")))),
    ("path-too-fast", "mission", _mission_path(_csv(GOOD_CSV.replace("60,", "5,")))),
    ("path-not-closed", "mission", _mission_path(_csv(GOOD_CSV.replace("120,0,2", "120,0,3")))),
    ("path-binary", "mission", _mission_path(_csv(bytes(range(256)) * 4, "path.png"))),
    ("path-nul-bytes", "mission", _mission_path(_csv(b"t,x,y,z\n\x00\x00\x00\n"))),
    ("path-a-folder", "mission", lambda tmp: [*M, "--seconds", "5", "--target-path", str(tmp)]),
    # --- mission: weights --------------------------------------------------------------
    (
        "weights-folder-missing",
        "mission",
        lambda tmp: [*M, "--seconds", "5", "--weights", str(tmp / "nowhere")],
    ),
    ("weights-target-missing", "mission", _weights(lambda f, t, o: t.unlink())),
    ("weights-obstacle-missing", "mission", _weights(lambda f, t, o: o.unlink())),
    ("weights-target-truncated", "mission", _weights(lambda f, t, o: _truncate(t))),
    ("weights-obstacle-header-only", "mission", _weights(lambda f, t, o: _truncate(o, 0.0005))),
    ("weights-target-empty", "mission", _weights(lambda f, t, o: t.write_bytes(b""))),
    ("weights-target-garbage", "mission", _weights(lambda f, t, o: t.write_bytes(os.urandom(999)))),
    ("weights-wrong-behavior", "mission", _weights(lambda f, t, o: shutil.copyfile(o, t))),
    ("weights-wrong-shape", "mission", _weights(_wrong_shape)),
    # --- mission: output folders ---------------------------------------------------------
    (
        "mission-out-under-a-file",
        "mission",
        lambda tmp: [*M, "--seconds", "5", "--out", str(_file(tmp) / "out")],
    ),
    (
        "mission-out-is-a-file",
        "mission",
        lambda tmp: [*M, "--seconds", "5", "--out", str(_file(tmp))],
    ),
    ("mission-out-in-proc", "mission", _args(*M, "--seconds", "5", "--out", "/proc/odin-mj/out")),
    # --- compare ---------------------------------------------------------------------------
    ("compare-seconds-below-one-period", "compare", _args("compare", "--seconds", "0.4")),
    ("compare-seconds-nan", "compare", _args("compare", "--seconds", "nan")),
    ("compare-seeds-zero", "compare", _args("compare", "--seeds", "0")),
    ("compare-seeds-negative", "compare", _args("compare", "--seeds", "-2")),
    ("compare-seeds-nan", "compare", _args("compare", "--seeds", "nan")),
    (
        "compare-lose-target-after-run",
        "compare",
        _args("compare", "--seconds", "30", "--lose-target", "30"),
    ),
    ("compare-sonar-dropout-2", "compare", _args("compare", "--sonar-dropout", "2")),
    ("compare-fail-thruster-9", "compare", _args("compare", "--fail-thruster", "9")),
    (
        "compare-bad-path-csv",
        "compare",
        lambda tmp: [
            "compare",
            "--seconds",
            "5",
            "--seeds",
            "1",
            "--out",
            str(tmp / "out"),
            "--target-path",
            str(_csv(GOOD_CSV.replace("120,", "50,"))(tmp)),
        ],
    ),
    (
        "compare-bad-weights",
        "compare",
        lambda tmp: [
            "compare",
            "--seconds",
            "5",
            "--seeds",
            "1",
            "--out",
            str(tmp / "out"),
            "--weights",
            str(tmp),
        ],
    ),
    (
        "compare-out-under-a-file",
        "compare",
        lambda tmp: ["compare", "--seconds", "5", "--seeds", "1", "--out", str(_file(tmp) / "o")],
    ),
    # --- train -----------------------------------------------------------------------------
    ("train-behavior-unknown", "train", _args("train", "dancing")),
    ("train-dof-unknown", "train", _train("--dof", "w")),
    ("train-learner-unknown", "train", _train("--learner", "oracle")),
    ("train-trials-zero", "train", _train("--trials", "0")),
    ("train-trials-negative", "train", _train("--trials", "-3")),
    ("train-trials-nan", "train", _train("--trials", "nan")),
    ("train-trials-too-many", "train", _train("--trials", "100000")),
    ("train-episodes-zero", "train", _train("--episodes", "0")),
    ("train-episodes-fraction", "train", _train("--episodes", "2.5")),
    ("train-iterations-negative", "train", _train("--iterations", "-5")),
    ("train-iterations-inf", "train", _train("--iterations", "inf")),
    ("train-workers-zero", "train", _train("--workers", "0")),
    ("train-workers-too-many", "train", _train("--workers", "100000")),
    ("train-replace-every-negative", "train", _train("--replace-every", "-1")),
    ("train-seed-negative", "train", _train("--seed", "-1")),
    ("learner-alpha-negative", "train", _learner_set("alpha=-1")),
    ("learner-alpha-nan", "train", _learner_set("alpha=NaN")),
    ("learner-gamma-2", "train", _learner_set("gamma=2")),
    ("learner-epsilon-1.5", "train", _learner_set("epsilon=1.5")),
    ("learner-hidden-zero", "train", _learner_set("hidden=[0]")),
    ("learner-hidden-text", "train", _learner_set('hidden="x"')),
    ("learner-hidden-fraction", "train", _learner_set("hidden=[1.5]")),
    ("learner-hidden-empty", "train", _learner_set("hidden=[]")),
    ("learner-gamma-text", "train", _learner_set('gamma="high"')),
    ("learner-n-actions-even", "train", _learner_set("n_actions=4")),
    ("learner-replay-size-huge", "train", _learner_set("replay_size=1000000000000")),
    ("learner-learning-rate-zero", "train", _learner_set("learning_rate=0")),
    ("learner-adam-betas-one", "train", _learner_set("adam_betas=[0.9, 1.0]")),
    ("learner-input-scaling-number", "train", _learner_set("input_scaling=2")),
    ("learner-optimizer-unknown", "train", _learner_set('optimizer="rmsprop"')),
    ("learner-field-unknown", "train", _learner_set("warp=9")),
    ("learner-not-json", "train", _learner_set("alpha=fast")),
    ("learner-no-equals", "train", _learner_set("alpha")),
    (
        "train-out-under-a-file",
        "train",
        lambda tmp: ["train", "target-following", "--trials", "1", "--out", str(_file(tmp) / "o")],
    ),
    # --- rollout ---------------------------------------------------------------------------
    ("rollout-seconds-nan", "rollout", _args("rollout", "--seconds", "nan")),
    ("rollout-seconds-zero", "rollout", _args("rollout", "--seconds", "0")),
    ("rollout-seconds-negative", "rollout", _args("rollout", "--seconds", "-1")),
    ("rollout-seconds-below-one-tick", "rollout", _args("rollout", "--seconds", "0.01")),
    ("rollout-seconds-too-long", "rollout", _args("rollout", "--seconds", "1e6")),
    ("rollout-controller-unknown", "rollout", _args("rollout", "--controller", "lqr")),
    (
        "rollout-out-under-a-file",
        "rollout",
        lambda tmp: ["rollout", "--no-video", "--seconds", "1", "--out", str(_file(tmp) / "o")],
    ),
    # --- figures ---------------------------------------------------------------------------
    (
        "figures-run-missing",
        "figures",
        lambda tmp: ["figures", "--run", str(tmp / "nowhere"), "--out", str(tmp / "out")],
    ),
    ("figures-no-convergence", "figures", _run_folder(None)),
    ("figures-convergence-empty", "figures", _run_folder("")),
    ("figures-convergence-truncated", "figures", _run_folder(json.dumps(_convergence())[:120])),
    ("figures-convergence-binary", "figures", _run_folder(bytes(range(256)))),
    ("figures-convergence-a-list", "figures", _run_folder("[1, 2, 3]")),
    ("figures-convergence-no-trials", "figures", _run_folder(_convergence(trials=[]))),
    (
        "figures-convergence-missing-key",
        "figures",
        _run_folder({k: v for k, v in _convergence().items() if k != "dof"}),
    ),
    ("figures-convergence-bad-behavior", "figures", _run_folder(_convergence(behavior="x"))),
    (
        "figures-convergence-nan-reward",
        "figures",
        _run_folder(json.dumps(_convergence()).replace("900.0", "NaN")),
    ),
    (
        "figures-convergence-ragged",
        "figures",
        _run_folder(_convergence(trials=[{"episode_rewards": [1.0]}, {"episode_rewards": [1, 2]}])),
    ),
    (
        "figures-convergence-text-reward",
        "figures",
        _run_folder(_convergence(trials=[{"episode_rewards": ["high"]}])),
    ),
    (
        "figures-partial-run",
        "figures",
        _run_folder(_convergence(config={"learner": "sonql-own", "trials": 13})),
    ),
    ("figures-trace-truncated", "figures", _run_folder(_convergence(), trace='{"rows": [[0, 1')),
    ("figures-trace-wrong-schema", "figures", _run_folder(_convergence(), trace='{"rows": [[0]]}')),
    (
        "figures-out-under-a-file",
        "figures",
        lambda tmp: [
            *_run_folder(_convergence())(tmp)[:3],
            "--out",
            str(_file(tmp) / "o"),
        ],
    ),
    # --- soak ------------------------------------------------------------------------------
    ("soak-hours-zero", "soak", _args("soak", "--hours", "0")),
    ("soak-hours-nan", "soak", _args("soak", "--hours", "nan")),
    ("soak-hours-negative", "soak", _args("soak", "--hours", "-1")),
    ("soak-hours-too-many", "soak", _args("soak", "--hours", "1e9")),
    ("soak-seed-negative", "soak", _args("soak", "--seed", "-1")),
]


def _run_cli(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's errors
        return exc.code


@pytest.fixture(scope="module", autouse=True)
def _warm_up():
    """Pay for the imports and the first physics, renderer and weights once, not in a case."""
    from odin_mj.apps import compare, figures, mission, rollout, soak, train  # noqa: F401
    from odin_mj.sim.physics import OdinPhysics

    OdinPhysics.from_pool()
    mission.load_agent()


def _snapshot(root: Path) -> dict[str, bytes | None]:
    return {
        str(p.relative_to(root)): (p.read_bytes() if p.is_file() else None)
        for p in sorted(root.rglob("*"))
    }


@pytest.mark.parametrize(("case", "command", "build"), CASES, ids=[c[0] for c in CASES])
def test_bad_input_fails_at_the_door(case, command, build, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # default output folders (runs/...) land in tmp_path
    argv = build(tmp_path)
    if "--out" not in argv and argv[0] in ("mission", "compare", "rollout"):
        argv = [*argv, "--out", str(tmp_path / "out")]
    before = _snapshot(tmp_path)
    capsys.readouterr()
    t0 = time.perf_counter()
    rc = _run_cli(argv)
    elapsed = time.perf_counter() - t0
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert rc == 2, (rc, captured.err)
    assert "Traceback" not in captured.err
    assert len(lines) == 1, captured.err
    assert lines[0].startswith(f"odin-mj {command}: error: "), lines[0]
    assert len(lines[0]) > len(f"odin-mj {command}: error: ") + 5  # says what is wrong
    # Nothing half-written: no new or changed file or folder anywhere under tmp_path (the
    # output folder is made only once every input has been checked).
    after = _snapshot(tmp_path)
    changed = sorted(k for k, v in after.items() if before.get(k, b"missing") != v)
    assert not changed, changed
    assert elapsed < FAST_S, f"{case} took {elapsed:.2f} s: checked too late"


def test_unwritable_output_folder(tmp_path, capsys):
    """A folder whose permissions forbid writing (meaningless for root, who may write there)."""
    if os.geteuid() == 0:
        pytest.skip("running as root: permission bits do not stop root from writing")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        rc = _run_cli(["mission", "--no-video", "--seconds", "5", "--out", str(locked / "o")])
    finally:
        locked.chmod(0o700)
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("odin-mj mission: error: ") and err.count("\n") == 1


def test_the_cases_good_path_is_good(tmp_path):
    """The path CSVs above break GOOD_CSV one way each; GOOD_CSV itself loads."""
    from odin_mj.tasks.paths import TargetPath

    assert TargetPath.from_csv(_csv(GOOD_CSV)(tmp_path)).period == 120.0


def test_there_are_enough_cases():
    assert len(CASES) >= 45
    assert len({c[0] for c in CASES}) == len(CASES)
