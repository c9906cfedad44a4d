"""Every size the command line takes has a cap, and a value above it ends the command at once:
exit status 2, one stderr line that names the option, the value, the cap and its reason, no
traceback, no file written (nothing that claims a finished run), within a few seconds (before
any path is generated, any trial planned or any learner allocated).

Each case runs `odin_mj.cli.main` in this process, as tests/test_bad_input.py does. The caps
themselves are ``odin_mj.sim.limits``; the last tests check that every documented use is
below them.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from odin_mj.cli import build_parser, main
from odin_mj.sim import limits

#: Seconds a case may take: the imports are paid by the first case of each command, and the
#: work a cap stops (a billion paths, a learner of 10^5-unit layers) would take hours.
FAST_S = 5.0


def _train(*argv: str) -> list[str]:
    return ["train", "target-following", "--trials", "1", "--episodes", "1", *argv]


def _learner(value: str) -> list[str]:
    return _train("--learner-set", value)


M = ("mission", "--no-video")
#: (id, command, argv, what the error line says after "error: ").
CASES = [
    ("mission-seconds-1e300", "mission", [*M, "--seconds", "1e300"], "1e300 is above the cap"),
    ("mission-seconds-a-day-and-more", "mission", [*M, "--seconds", "86401"], "86400 s"),
    ("compare-seconds-1e300", "compare", ["compare", "--seconds", "1e300"], "above the cap"),
    ("compare-seeds-million", "compare", ["compare", "--seeds", "1000000"], "1000 seeds"),
    (
        "benchmark-random-billion",
        "benchmark",
        ["benchmark", "--paths", "random:1000000000"],
        "1000000000 random paths, above the cap of 1000 paths",
    ),
    (
        "benchmark-random-sum",
        "benchmark",
        ["benchmark", "--paths", "random:600,default,random:600"],
        "1200 random paths",
    ),
    (
        "benchmark-random-not-a-count",
        "benchmark",
        ["benchmark", "--paths", "random:many"],
        "random:N with N an integer",
    ),
    ("benchmark-seconds-1e300", "benchmark", ["benchmark", "--seconds", "1e300"], "above the cap"),
    ("benchmark-seeds-million", "benchmark", ["benchmark", "--seeds", "1000000"], "above the cap"),
    ("benchmark-workers-huge", "benchmark", ["benchmark", "--workers", "100000"], "processes"),
    ("paths-random-billion", "paths", ["paths", "--random", "1000000000"], "1000 paths"),
    ("train-trials-million", "train", _train("--trials", "1000000"), "1000 trials"),
    ("train-episodes-million", "train", _train("--episodes", "1000000"), "1000 episodes"),
    ("train-iterations-billion", "train", _train("--iterations", "1000000000"), "periods"),
    ("train-workers-huge", "train", _train("--workers", "100000"), "4 per core"),
    (
        "learner-hidden-wide",
        "train",
        _learner("hidden=[100000,100000,100000,100000,100000,100000]"),
        "above the cap of 512 units",
    ),
    ("learner-hidden-deep", "train", _learner("hidden=[8,8,8,8,8,8]"), "above the cap of 4 lay"),
    ("learner-n-actions-billion", "train", _learner("n_actions=1000000001"), "1001 levels"),
    ("learner-replay-billion", "train", _learner("replay_size=1000000000"), "1000000 samples"),
    ("learner-batch-million", "train", _learner("replay_batch=1000001"), "1024 samples"),
    ("learner-updates-huge", "train", _learner("updates_per_step=100000"), "64 minibatches"),
    ("learner-n-actions-text", "train", _learner('n_actions="21"'), "must be an integer"),
    ("learner-n-actions-fraction", "train", _learner("n_actions=20.5"), "must be an integer"),
    (
        "sweep-hidden-wide",
        "sweep",
        [
            "sweep",
            "target-following",
            "--trials",
            "1",
            "--episodes",
            "1",
            "--learner-set",
            "hidden=[[4,2],[100000,100000]]",
        ],
        "above the cap of 512 units",
    ),
    ("soak-hours-million", "soak", ["soak", "--hours", "1e6"], "168 h"),
    ("rollout-seconds-1e300", "rollout", ["rollout", "--seconds", "1e300"], "3600 s"),
]


def _run_cli(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's errors
        return exc.code


def _snapshot(root: Path) -> dict[str, bytes | None]:
    return {
        str(p.relative_to(root)): (p.read_bytes() if p.is_file() else None)
        for p in sorted(root.rglob("*"))
    }


@pytest.mark.parametrize(("case", "command", "argv", "says"), CASES, ids=[c[0] for c in CASES])
def test_a_size_above_its_cap_ends_the_command_at_once(
    case, command, argv, says, tmp_path, capsys, monkeypatch
):
    monkeypatch.chdir(tmp_path)  # default output folders (runs/...) land in tmp_path
    out = ["--out", str(tmp_path / "out")] if command not in ("soak",) else []
    before = _snapshot(tmp_path)
    capsys.readouterr()
    t0 = time.perf_counter()
    rc = _run_cli([*argv, *out])
    elapsed = time.perf_counter() - t0
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert rc == 2, (rc, captured.err)
    assert "Traceback" not in captured.err
    assert len(lines) == 1, captured.err
    assert lines[0].startswith(f"odin-mj {command}: error: "), lines[0]
    assert says in lines[0], lines[0]
    if "above" in says:  # a cap's message gives its reason, in parentheses
        assert lines[0].endswith(")"), lines[0]
    assert "wrote" not in captured.out
    after = _snapshot(tmp_path)
    assert after == before, sorted(set(after) - set(before))
    assert elapsed < FAST_S, f"{case} took {elapsed:.2f} s: refused too late"


#: The largest documented use of each size (docs/, renders/, the README): they all parse.
DOCUMENTED = [
    ["mission", "--seconds", "600"],
    ["compare", "--seconds", "600", "--seeds", "3"],
    ["benchmark", "--paths", "random:30", "--seeds", "3", "--seconds", "600", "--workers", "2"],
    ["paths", "--random", "30", "--out", "x"],
    ["train", "target-following", "--trials", "13", "--episodes", "16", "--iterations", "1000"],
    ["soak", "--hours", "10"],
    ["rollout", "--seconds", "60"],
]


@pytest.mark.parametrize("argv", DOCUMENTED, ids=lambda a: a[0])
def test_every_documented_size_is_below_its_cap(argv):
    args = build_parser(only=(argv[0],)).parse_args(argv)
    assert args.command == argv[0]


def test_caps_are_far_above_the_documented_uses():
    """The reasons' arithmetic: each cap at least 4 times the largest documented value."""
    documented = {
        limits.MISSION_SECONDS: 600,
        limits.ROLLOUT_SECONDS: 60,
        limits.SOAK_HOURS: 10,
        limits.PATHS: 30,
        limits.TRIALS: 13,
        limits.EPISODES: 16,
        limits.ITERATIONS: 1000,
        limits.SEEDS: 3,
        limits.HIDDEN_UNITS: 64,
        limits.ACTION_LEVELS: 21,
        limits.REPLAY_SIZE: 10_000,
        limits.REPLAY_BATCH: 32,
        limits.UPDATES_PER_STEP: 8,
        limits.VIDEO_PIXELS: 640,
    }
    for cap, used in documented.items():
        assert cap.value >= 4 * used, cap
        assert cap.reason and cap.describe().endswith(f" {cap.unit} ({cap.reason})")
    assert limits.WORKERS.value >= 4  # at least four on a one-core machine
    assert limits.HIDDEN_LAYERS.value >= 2  # Tables I and II have two hidden layers
