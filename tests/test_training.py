"""`odin-mj train` smoke run, determinism and resume, on a tiny budget."""

import dataclasses
import json

import numpy as np
import pytest

from odin_mj.apps.train import run_trial
from odin_mj.apps.trial import TrainConfig
from odin_mj.cli import main


def test_train_smoke_run_writes_valid_convergence(tmp_path):
    out = tmp_path / "run"
    assert (
        main(
            [
                "train",
                "target-following",
                "--trials",
                "2",
                "--episodes",
                "2",
                "--iterations",
                "15",
                "--workers",
                "2",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    conv = json.loads((out / "convergence.json").read_text())
    assert conv["behavior"] == "target-following" and conv["dof"] == "x"
    assert isinstance(conv["config"], dict)
    assert len(conv["trials"]) == 2
    for trial in conv["trials"]:
        assert isinstance(trial["seed"], int)
        assert len(trial["episode_rewards"]) == 2
        assert all(-15 <= r <= 15 for r in trial["episode_rewards"])


def test_resuming_equals_an_uninterrupted_run(tmp_path):
    cfg = TrainConfig("obstacle-avoidance", "all", trials=1, episodes=2, iterations=10)
    whole = run_trial(cfg, 0, tmp_path / "whole")
    half = TrainConfig("obstacle-avoidance", "all", trials=1, episodes=1, iterations=10)
    run_trial(half, 0, tmp_path / "resumed")  # "interrupted" after one episode
    resumed = run_trial(cfg, 0, tmp_path / "resumed")
    np.testing.assert_array_equal(whole["episode_rewards"], resumed["episode_rewards"])
    a = (tmp_path / "whole" / "trials" / "trial_00.ckpt").read_bytes()
    b = (tmp_path / "resumed" / "trials" / "trial_00.ckpt").read_bytes()
    assert len(a) > 0 and len(b) > 0


def test_each_behavior_has_its_default_learner_named_in_the_run_config():
    """Target following learns on Table II's 4-2 network by default (sonql-sat); obstacle
    avoidance and train mission keep sonql-gap. The resolved name is the config's."""
    from odin_mj.apps.trial import nql_config

    follow = TrainConfig()
    assert follow.learner == "sonql-sat" and follow.to_dict()["learner"] == "sonql-sat"
    nql = nql_config(follow)
    assert nql.hidden == (4, 2) and nql.optimizer == "sgd"
    assert (nql.saturation_penalty, nql.saturation_margin) == (0.01, 3.0)
    assert TrainConfig("obstacle-avoidance", "all").learner == "sonql-gap"
    assert nql_config(TrainConfig("obstacle-avoidance", "all")).hidden == (32, 32)
    assert TrainConfig("mission", "all").learner == "sonql-gap"
    assert TrainConfig(learner="paper").learner == "paper"


def test_learner_overrides_replace_preset_fields_and_bad_ones_fail(tmp_path, capsys):
    import pytest

    from odin_mj.apps.trial import nql_config

    cfg = TrainConfig(
        learner="sonql-gap", learner_overrides={"replay_priority": 0.0, "hidden": [8, 8]}
    )
    nql = nql_config(cfg)
    assert nql.replay_priority == 0.0 and nql.hidden == (8, 8)
    assert nql.optimizer == "adam"  # the rest of the sonql-wide preset is kept
    default = nql_config(TrainConfig(learner="sonql-gap"))  # with the own-velocity input
    assert default.hidden == (32, 32) and default.action_gap == 0.95
    assert default.updates_per_step == 2
    two_inputs = nql_config(TrainConfig(learner="sonql-gap", own_velocity_input=False))
    assert two_inputs == dataclasses.replace(default, input_range=(3.0, 0.3))
    assert nql_config(TrainConfig(learner="sonql-wide")).action_gap == 0.0
    with pytest.raises(ValueError, match="unknown learner overrides"):
        TrainConfig(learner_overrides={"no_such_field": 1})
    with pytest.raises(ValueError, match="epsilon"):
        TrainConfig(learner_overrides={"epsilon": 2.0})
    # The CLI reports a bad override without a traceback, before any work.
    assert main(["train", "target-following", "--learner-set", "hiden=[4]", "--out", str(tmp_path)])
    assert "unknown learner overrides" in capsys.readouterr().err
    assert not (tmp_path / "convergence.json").exists()


def test_resume_accepts_the_same_overrides(tmp_path):
    cfg = TrainConfig(
        "obstacle-avoidance",
        "all",
        trials=1,
        episodes=1,
        iterations=5,
        learner_overrides={"hidden": [6, 4]},
    )
    from odin_mj.apps.train import train

    first = train(cfg, tmp_path)
    again = train(cfg, tmp_path)  # JSON round trip of the overrides: the same configuration
    assert first["trials"] == again["trials"]


def test_a_run_grows_by_trials_and_episodes_as_if_asked_for_at_first(tmp_path):
    """Resuming with more trials or episodes continues the run (the result equals a run that
    asked for them at first); fewer, or any other setting changed, is refused."""
    from odin_mj.apps.train import train

    def cfg(**kw) -> TrainConfig:
        return TrainConfig("obstacle-avoidance", "all", iterations=5, **kw)

    grown = tmp_path / "grown"
    train(cfg(trials=1, episodes=1), grown)
    result = train(cfg(trials=2, episodes=2), grown)
    straight = train(cfg(trials=2, episodes=2), tmp_path / "straight")
    assert result["trials"] == straight["trials"]
    assert all(len(t["episode_rewards"]) == 2 for t in result["trials"])
    for shrunk in (
        cfg(trials=1, episodes=2),
        cfg(trials=2, episodes=1),
        cfg(trials=2, episodes=2, seed=1),
    ):
        with pytest.raises(ValueError, match="another configuration"):
            train(shrunk, grown)


def _children(pid: int) -> set[int]:
    from pathlib import Path

    kids = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            kids.add(int(stat.parent.name))
    return kids


def test_sigterm_stops_the_training_workers(tmp_path):
    """A `kill` of a running `odin-mj train` takes its pool workers with it."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    import pytest

    if not Path("/proc/self/stat").exists():
        pytest.skip("needs /proc")
    cmd = [
        sys.executable,
        "-m",
        "odin_mj.cli",
        "train",
        "target-following",
        "--trials",
        "2",
        "--iterations",
        "5000",
        "--workers",
        "2",
        "--out",
        str(tmp_path),
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    kids: set[int] = set()
    while time.monotonic() < deadline and len(kids) < 3:  # the manager and two workers
        time.sleep(0.5)
        kids = _children(proc.pid)
    assert len(kids) >= 3, kids
    time.sleep(2.0)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) != 0
    deadline = time.monotonic() + 10  # multiprocessing's resource tracker takes ~1 s more
    alive = list(kids)
    while alive and time.monotonic() < deadline:
        time.sleep(0.25)
        alive = [k for k in kids if Path(f"/proc/{k}").exists()]
    for k in alive:  # do not leave them behind even if the test fails
        os.kill(k, signal.SIGKILL)
    assert not alive


def test_own_velocity_and_saturated_reset_switches(tmp_path):

    from odin_mj.apps.trial import nql_config
    from odin_mj.sim.control import MAX_SPEED_MPS

    # Training settings, not presets: on by default for target following, whatever the
    # learner; off with the flags (Table II's inputs, only a lost target re-places).
    assert TrainConfig().uses_own_velocity and TrainConfig().uses_saturated_reset
    assert TrainConfig(learner="paper").uses_own_velocity
    paper = TrainConfig(learner="paper", own_velocity_input=False, saturated_reset=False)
    assert not paper.uses_own_velocity and not paper.uses_saturated_reset
    assert nql_config(paper).input_range == (3.0, 0.3)  # Table II
    assert not TrainConfig(own_velocity_input=False).uses_own_velocity
    assert not TrainConfig("obstacle-avoidance", "all").uses_own_velocity
    cfg = TrainConfig(
        learner="sonql-gap",
        own_velocity_input=True,
        saturated_reset=True,
        iterations=12,
        episodes=1,
    )
    assert cfg.uses_own_velocity and cfg.uses_saturated_reset
    assert nql_config(cfg) == nql_config(TrainConfig(learner="sonql-gap"))  # the defaults
    assert nql_config(cfg).input_range == (3.0, 0.3, MAX_SPEED_MPS)
    assert not TrainConfig("obstacle-avoidance", own_velocity_input=True).uses_own_velocity
    result = run_trial(cfg, 0, tmp_path / "run")
    assert len(result["episode_rewards"]) == 1
    args = ["train", "target-following", "--learner", "sonql-gap", "--own-velocity-input"]
    args += ["--saturated-reset"]
    args += ["--trials", "1", "--episodes", "1", "--iterations", "5"]
    assert main([*args, "--out", str(tmp_path / "cli")]) == 0
    conv = json.loads((tmp_path / "cli" / "convergence.json").read_text())
    assert conv["train_config"]["own_velocity_input"] is True
    assert conv["train_config"]["saturated_reset"] is True
    assert len(conv["config"]["nql"]["input_range"]) == 3


def test_recycling_learners_report_their_recycled_units(tmp_path):
    """A trial of a recycling learner (sonql-recycle: checks every 100 updates, 4 a period)
    says how many units it renewed; the others' results keep their keys."""
    from odin_mj.apps.trial import nql_config

    cfg = TrainConfig(learner="sonql-recycle", iterations=30, episodes=1)
    assert nql_config(cfg).hidden == (4, 2) and nql_config(cfg).recycle_period == 100
    result = run_trial(cfg, 0, tmp_path / "recycle")
    assert isinstance(result["recycled_units"], int) and result["recycled_units"] >= 0
    plain = run_trial(TrainConfig(learner="sonql-sgd", iterations=5, episodes=1), 0, tmp_path / "p")
    assert set(plain) == {"seed", "episode_rewards"}


def test_figures_from_a_tiny_run(tmp_path):
    """`odin-mj figures` writes Figs. 9-11 (PNG + JSON) from a run; a 3-input net's Fig. 10
    has the two own-velocity slices."""
    run, out = tmp_path / "run", tmp_path / "figs"
    args = ["train", "target-following", "--trials", "1", "--episodes", "2", "--iterations", "8"]
    assert main([*args, "--workers", "1", "--out", str(run)]) == 0
    assert main(["figures", "--run", str(run), "--out", str(out)]) == 0
    for name in ("fig9", "fig10", "fig11"):
        assert (out / f"{name}.png").stat().st_size > 1000
        json.loads((out / f"{name}.json").read_text())
    fig11 = json.loads((out / "fig11.json").read_text())
    assert fig11["trials"] == 1 and fig11["episodes"] == 2 and fig11["learner"] == "sonql-sat"
    fig10 = json.loads((out / "fig10.json").read_text())
    assert len(fig10["slices"]) == 2
    for grid in fig10["slices"].values():
        a = np.array(grid)
        assert a.shape == (61, 61) and np.all(np.abs(a) <= 1.0)
    assert main(["figures", "--run", str(tmp_path / "none"), "--out", str(out)]) == 2


def test_obstacle_avoidance_figures_include_the_learnt_map(tmp_path):
    run, out = tmp_path / "run", tmp_path / "figs"
    args = ["train", "obstacle-avoidance", "--dof", "all", "--trials", "1", "--episodes", "1"]
    assert main([*args, "--iterations", "6", "--workers", "1", "--out", str(run)]) == 0
    assert main(["figures", "--run", str(run), "--out", str(out)]) == 0
    assert (out / "oa_map.png").stat().st_size > 1000
    oa = json.loads((out / "oa_map.json").read_text())
    assert set(oa["actions"]) == {"x", "y", "z"} and len(oa["x_o"]) == 81
    assert all(abs(a) <= 1.0 for actions in oa["actions"].values() for a in actions)
    assert (out / "convergence_obstacle-avoidance_all.json").exists()


def test_swap_learner_takes_one_dof_from_another_checkpoint(tmp_path):
    """training/swap_learner.py: the shipped weights with x from a trial; the other learners
    and the obstacle-avoidance file unchanged; clear errors on a file that does not fit."""
    from swap_learner import main as swap_main  # training/swap_learner.py

    from odin_mj.apps.trial import nql_config
    from odin_mj.behavior.agent import WEIGHTS_DIR
    from odin_mj.behavior.behaviors import TargetFollowingBehavior
    from odin_mj.learning.checkpoint import read_checkpoint

    # The shipped weights' learner (sonql-gap), not today's default for target following.
    shipped_learner = nql_config(TrainConfig(learner="sonql-gap"))
    donor = TargetFollowingBehavior(shipped_learner, seed=5, dofs=(0,))
    donor.save(tmp_path / "donor.ckpt")
    out = tmp_path / "w"
    source = ["--source", str(tmp_path / "donor.ckpt")]
    assert swap_main([*source, "--dof", "x", "--out", str(out)]) == 0
    swapped = read_checkpoint(out / "target_following.ckpt")["learners"]
    shipped = read_checkpoint(WEIGHTS_DIR / "target_following.ckpt")["learners"]
    given = read_checkpoint(tmp_path / "donor.ckpt")["learners"]["x"]
    for a, b in zip(swapped["x"]["network"], given["network"], strict=True):
        assert np.array_equal(a, b)
    assert "replay" not in swapped["x"]
    for dof in ("y", "z"):
        for a, b in zip(swapped[dof]["network"], shipped[dof]["network"], strict=True):
            assert np.array_equal(a, b)
    oa = "obstacle_avoidance.ckpt"
    assert (out / oa).read_bytes() == (WEIGHTS_DIR / oa).read_bytes()
    bad = [[*source, "--dof", "y"]]  # the donor has no y
    bad.append(["--source", str(WEIGHTS_DIR / oa), "--dof", "x"])  # not target following
    bad.append(["--source", str(tmp_path / "none.ckpt"), "--dof", "x"])
    for args in bad:
        assert swap_main([*args, "--out", str(tmp_path / "bad")]) == 2


def test_ship_weights_from_a_mission_run_picks_each_learner_by_its_own_critic(tmp_path):
    """training/ship_weights.py --mission: per behavior and DOF, the trial whose own critic
    has the best mean over the last three episodes, that trial's learner in the file."""
    from ship_weights import assemble_mission  # training/ship_weights.py

    from odin_mj.apps.trial import nql_config_for
    from odin_mj.behavior.behaviors import ObstacleAvoidanceBehavior, TargetFollowingBehavior
    from odin_mj.learning.checkpoint import read_checkpoint

    cfg = TrainConfig(behavior="mission", dof="all")
    run = tmp_path / "run"
    classes = {
        "target-following": TargetFollowingBehavior,
        "obstacle-avoidance": ObstacleAvoidanceBehavior,
    }
    for k in (0, 1):
        for name, cls in classes.items():
            folder = run / "trials" / f"trial_{k:02d}"
            folder.mkdir(parents=True, exist_ok=True)
            cls(nql_config_for(cfg, name), seed=10 + k, dofs=(0, 1, 2)).save(
                folder / cls.weights_file
            )
    # Who wins, per learner (the first episode, which scores the other way, is not counted).
    wins = {"target-following": (1, 0, 1), "obstacle-avoidance": (0, 1, 0)}

    def episodes(k: int) -> list[dict]:
        late = {
            name: {d: 900.0 + 50 * (w[i] == k) for i, d in enumerate("xyz")}
            for name, w in wins.items()
        }
        early = {
            name: {d: 1000.0 - 50 * (w[i] == k) for i, d in enumerate("xyz")}
            for name, w in wins.items()
        }
        return [early, late, late, late]

    trials = [
        {"seed": 10 + k, "episode_rewards": [0.0] * 4, "episode_rewards_by_behavior": episodes(k)}
        for k in (0, 1)
    ]
    conv = {"behavior": "mission", "train_config": cfg.to_dict(), "trials": trials}
    (run / "convergence.json").write_text(json.dumps(conv))
    picks = assemble_mission(run, tmp_path / "w")
    assert picks == {name: dict(zip("xyz", w, strict=True)) for name, w in wins.items()}
    for name, cls in classes.items():
        shipped = read_checkpoint(tmp_path / "w" / cls.weights_file)["learners"]
        for i, dof in enumerate("xyz"):
            source = run / "trials" / f"trial_{wins[name][i]:02d}" / cls.weights_file
            expected = read_checkpoint(source)["learners"][dof]["network"]
            for a, b in zip(shipped[dof]["network"], expected, strict=True):
                assert np.array_equal(a, b), (name, dof)
            assert "replay" not in shipped[dof]
    conv["behavior"] = "target-following"
    (run / "convergence.json").write_text(json.dumps(conv))
    with pytest.raises(ValueError, match="not a train mission run"):
        assemble_mission(run, tmp_path / "w2")


def test_validation_pick_takes_the_eligible_trial_closest_to_the_reference(tmp_path, capsys):
    """training/validation_pick.py: the worst ratio to the reference decides; a trial that
    loses the target or touches the pool is out however well it tracks."""
    from validation_pick import main as pick_main  # training/validation_pick.py

    def bench(name, visible=1.0, collisions=0, x=0.1, y=0.2, z=0.1, jerk=0.3):
        s = {"visible_worst_path": visible, "collisions": collisions, "mean_jerk": jerk}
        s.update(rmse_free_x=x, rmse_free_y=y, rmse_free_z=z)
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps({"summary": {"hybrid": s}}))
        return str(path)

    ref = bench("ref")
    trials = [
        bench("a", x=0.2),  # worst ratio 2.0
        bench("b", y=0.3, jerk=0.45),  # 1.5: the pick
        bench("c", visible=0.9, x=0.05),  # out: loses the target
        bench("d", collisions=3, x=0.05),  # out: touches the pool
    ]
    assert pick_main(["--reference", ref, *trials]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith(f"pick: {trials[1]} ")
    assert pick_main(["--reference", ref, trials[2], trials[3]]) == 1
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(SystemExit, match="not a benchmark.json"):
        pick_main(["--reference", ref, str(tmp_path / "bad.json")])


def test_validation_pick_assembles_each_learner_from_its_best_eligible_trial(tmp_path, capsys):
    """training/validation_pick.py --assemble: x, y and z each from the eligible trial that
    tracks that DOF best, obstacle avoidance from the one with the most clearance; a trial that
    loses the target gives nothing, however well it tracks; a folder that does not load is a
    clear error."""
    from validation_pick import main as pick_main  # training/validation_pick.py

    from odin_mj.apps.trial import nql_config_for
    from odin_mj.behavior.behaviors import ObstacleAvoidanceBehavior, TargetFollowingBehavior
    from odin_mj.learning.checkpoint import read_checkpoint

    cfg = TrainConfig(behavior="mission", dof="all")
    classes = {
        "target-following": TargetFollowingBehavior,
        "obstacle-avoidance": ObstacleAvoidanceBehavior,
    }

    def trial(k, visible=1.0, x=0.2, y=0.2, z=0.2, clearance=2.0):
        folder = tmp_path / "run" / "trials" / f"trial_{k:02d}"
        folder.mkdir(parents=True)
        for name, cls in classes.items():
            cls(nql_config_for(cfg, name), seed=10 + k, dofs=(0, 1, 2)).save(
                folder / cls.weights_file
            )
        s = {"visible_worst_path": visible, "collisions": 0, "mean_jerk": 0.3}
        s.update(rmse_free_x=x, rmse_free_y=y, rmse_free_z=z, min_clearance_worst_m=clearance)
        path = tmp_path / f"t{k}.json"
        bench = {"settings": {"weights": str(folder)}, "summary": {"hybrid": s}}
        path.write_text(json.dumps(bench))
        return str(path)

    ref = tmp_path / "ref.json"
    ref.write_text(
        json.dumps(
            {
                "summary": {
                    "hybrid": {
                        m: 0.2 for m in ("rmse_free_x", "rmse_free_y", "rmse_free_z", "mean_jerk")
                    }
                }
            }
        )
    )
    evals = [
        trial(0, x=0.1, clearance=2.5),  # x and obstacle avoidance
        trial(1, y=0.1, z=0.15),  # y
        trial(2, z=0.1),  # z
        trial(3, visible=0.5, x=0.01, y=0.01, z=0.01, clearance=3.0),  # out
    ]
    out = tmp_path / "w"
    assert pick_main(["--reference", str(ref), *evals, "--assemble", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    want = {"x": 0, "y": 1, "z": 2}
    learners = read_checkpoint(out / TargetFollowingBehavior.weights_file)["learners"]
    for dof, k in want.items():
        folder = tmp_path / "run" / "trials" / f"trial_{k:02d}"
        source = read_checkpoint(folder / TargetFollowingBehavior.weights_file)["learners"][dof]
        for a, b in zip(learners[dof]["network"], source["network"], strict=True):
            assert np.array_equal(a, b), dof
        assert "replay" not in learners[dof]
    oa = ObstacleAvoidanceBehavior.weights_file
    assert (out / oa).read_bytes() == (tmp_path / "run/trials/trial_00" / oa).read_bytes()
    TargetFollowingBehavior.load(out / TargetFollowingBehavior.weights_file)
    (tmp_path / "run/trials/trial_01" / TargetFollowingBehavior.weights_file).write_bytes(b"x")
    args = ["--reference", str(ref), *evals, "--assemble", str(tmp_path / "w2")]
    assert pick_main(args) == 2
    assert "validation_pick:" in capsys.readouterr().err


def test_policy_signs_counts_the_states_where_a_learner_pushes_the_wrong_way(tmp_path, capsys):
    """training/policy_signs.py: a learner pushing away from the obstacle on both sides scores
    0, one pushing the same way on both sides 0.5 (it learnt one side), one pushing toward it
    1; target following likewise toward the target; a corrupt file is a clear error."""
    from policy_signs import main as signs_main  # training/policy_signs.py
    from policy_signs import obstacle_signs, target_signs

    from odin_mj.apps.trial import nql_config_for
    from odin_mj.behavior.behaviors import ObstacleAvoidanceBehavior, TargetFollowingBehavior

    cfg = TrainConfig(behavior="mission", dof="all")
    oa = ObstacleAvoidanceBehavior(nql_config_for(cfg, "obstacle-avoidance"), seed=1)
    tf = TargetFollowingBehavior(nql_config_for(cfg, "target-following"), seed=1)
    policies = {
        0: lambda s: -np.sign(s[0]) * 0.6,  # away from the obstacle, toward the target's error
        1: lambda s: 0.6,  # one way whatever the side
        2: lambda s: np.sign(s[0]) * 0.6,  # toward the obstacle
    }
    for d, f in policies.items():
        oa.learners[d].greedy = f
        tf.learners[d].greedy = lambda s, f=f: -f(s)
    o, t = obstacle_signs(oa), target_signs(tf)
    assert [o[k]["wrong_share"] for k in "xyz"] == [0.0, 0.5, 1.0]
    assert [t[k]["wrong_share"] for k in "xyz"] == [0.0, 0.5, 1.0]
    assert min(o["y"]["wrong_at_m"]) > 0  # +0.6 pushes into an obstacle on the + side only
    if tf.uses_own_velocity:  # ODIN moving away is swept too: twice the states
        assert len(t["z"]["wrong_at_m"]) == 52

    folder = tmp_path / "w"
    folder.mkdir()
    for b in (
        ObstacleAvoidanceBehavior(nql_config_for(cfg, "obstacle-avoidance"), seed=2),
        TargetFollowingBehavior(nql_config_for(cfg, "target-following"), seed=2),
    ):
        b.save(folder / b.weights_file)
    out = tmp_path / "signs.json"
    assert signs_main([str(folder), "--json", str(out)]) == 0
    table = json.loads(out.read_text())[str(folder)]
    assert set(table) == {"obstacle_avoidance", "target_following"}
    assert all(0.0 <= v["wrong_share"] <= 1.0 for b in table.values() for v in b.values())
    assert str(folder) in capsys.readouterr().out
    (folder / TargetFollowingBehavior.weights_file).write_bytes(b"not a checkpoint")
    assert signs_main([str(folder)]) == 2
    assert "policy_signs:" in capsys.readouterr().err


def test_trial_history_reruns_a_trial_bitwise_and_describes_each_episode(tmp_path, capsys):
    """training/trial_history.py: the rerun, episode by episode, gives the run's own rewards,
    keeps every episode's checkpoint and describes its networks."""
    from trial_history import main as history_main  # training/trial_history.py

    from odin_mj.apps.train import train

    cfg = TrainConfig("target-following", "x", trials=2, episodes=2, iterations=8)
    run = train(cfg, tmp_path / "run")
    assert (
        history_main(["--run", str(tmp_path / "run"), "--trial", "1", "--out", str(tmp_path / "h")])
        == 0
    )
    lines = capsys.readouterr().out.splitlines()
    rewards = [float(line.split()[3]) for line in lines if line.startswith("episode ")]
    assert rewards == run["trials"][1]["episode_rewards"]
    described = [json.loads(line.split(" ", 2)[2]) for line in lines if line.startswith("ep0")]
    assert [d["updates"] for d in described] == sorted(d["updates"] for d in described)
    assert len(described) == 2 and all(len(d["slope"]) == 2 for d in described)
    assert sorted(p.name for p in (tmp_path / "h" / "kept").iterdir()) == ["ep01.ckpt", "ep02.ckpt"]
    with pytest.raises(SystemExit, match="not 5"):
        history_main(["--run", str(tmp_path / "run"), "--trial", "5", "--out", str(tmp_path / "x")])


def test_summarize_writes_one_row_per_run_and_refuses_a_folder_without_a_run(tmp_path, capsys):
    """training/summarize.py: the ablation row counts trials >= 900 per episode and those that
    stay there from episode 5; a folder with no convergence.json is a usage error."""
    from summarize import main as summarize_main  # training/summarize.py

    rewards = [[100.0, 950, 960, 970, 980, 990], [950.0, 960, 970, 980, 899, 990]]
    run = tmp_path / "r1"
    run.mkdir()
    (run / "convergence.json").write_text(
        json.dumps(
            {
                "behavior": "target-following",
                "dof": "x",
                "wall_time_s": 90.0,
                "trials": [{"seed": k, "episode_rewards": r} for k, r in enumerate(rewards)],
                "train_config": {
                    "learner": "sonql-sgd",
                    "own_velocity_input": True,
                    "saturated_reset": True,
                    "ground_truth": False,
                    "learner_overrides": {"saturation_penalty": 0.01},
                },
            }
        )
    )
    summarize_main([str(run)])
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert "saturation_penalty=0.01" in last and "2 trials; r1" in last
    assert "| 1 2 2 2 1 2 | 1/2 | 990 | 1.5 min |" in last
    with pytest.raises(SystemExit) as exc:
        summarize_main([str(tmp_path / "empty")])
    assert exc.value.code == 2
    assert "no convergence.json" in capsys.readouterr().err


def test_bitwise_ab_compares_results_and_ignores_timing(tmp_path):
    """training/bitwise_ab.py: timing fields and figures aside, any changed value or missing
    file is a difference."""
    import json

    from bitwise_ab import compare  # training/bitwise_ab.py

    a, b = tmp_path / "a", tmp_path / "b"
    for root, wall, reward in ((a, 1.0, [1.0, 2.0]), (b, 9.0, [1.0, 2.0])):
        (root / "run").mkdir(parents=True)
        (root / "run" / "c.json").write_text(json.dumps({"wall_time_s": wall, "r": reward}))
        (root / "fig.png").write_bytes(bytes([int(wall)]))
        (root / "w.ckpt").write_bytes(b"\x00\x01")
    assert compare(a, b) == {"same": ["run/c.json", "w.ckpt"], "differ": [], "missing": []}
    (b / "run" / "c.json").write_text(json.dumps({"wall_time_s": 1.0, "r": [1.0, 2.0000001]}))
    (b / "w.ckpt").unlink()
    assert compare(a, b) == {"same": [], "differ": ["run/c.json"], "missing": ["w.ckpt"]}


def test_bitwise_ab_refuses_a_folder_that_is_not_a_checkout(tmp_path, capsys):
    from bitwise_ab import main as ab_main  # training/bitwise_ab.py

    with pytest.raises(SystemExit) as err:
        ab_main(["--trees", str(tmp_path), str(tmp_path)])
    assert err.value.code == 2
    assert "not an odin-mj checkout" in capsys.readouterr().err
