"""The trial spec (odin_mj.apps.trial): its fingerprint, the spec files a run writes, and the
resume that compares them (and, for a run folder without spec.json, its train_config)."""

import dataclasses
import hashlib
import json

import pytest

from odin_mj.apps.train import run_trial, train
from odin_mj.apps.trial import (
    GROWABLE_FIELDS,
    SPEC_FILE,
    TrainConfig,
    episode_rng,
    resume_conflict,
    seed_of_trial,
)

#: TrainConfig()'s fingerprint, computed once: a change here makes every run written so far
#: refuse to resume, so it must only change with what a run is.
DEFAULT_FINGERPRINT = "5c4264b1f5094e89db39d652ba8ea48cb1dfd996486fc4d93a1bd2fcbde622b6"


def test_the_default_spec_has_a_stable_fingerprint():
    cfg = TrainConfig()
    assert cfg.fingerprint == DEFAULT_FINGERPRINT
    canonical = json.dumps(cfg.fingerprinted(), sort_keys=True, separators=(",", ":"))
    assert hashlib.sha256(canonical.encode()).hexdigest() == DEFAULT_FINGERPRINT
    assert TrainConfig(learner="sonql-sat").fingerprint == DEFAULT_FINGERPRINT  # resolved learner


#: One changed value per field a resume must not change (a mission's own fields on a mission).
TARGET_FOLLOWING = {
    "behavior": "obstacle-avoidance",
    "dof": "y",
    "iterations": 999,
    "seed": 1,
    "learner": "paper",
    "ground_truth": True,
    "replace_every": 10,
    "replace_offset_m": 1.0,
    "velocity_input": "relative",
    "own_velocity_input": False,
    "saturated_reset": False,
    "coordinator": "schema",
    "tracker_overrides": {"alpha": 0.8},
    "control_overrides": {"reference_tau_s": 0.4},
    "learner_overrides": {"gamma": 0.8},
}
MISSION = {"mission_path": "holdout", "path_seed": 8}


def test_every_field_that_matters_changes_the_fingerprint():
    fields = {f.name for f in dataclasses.fields(TrainConfig)}
    assert TARGET_FOLLOWING.keys() | MISSION.keys() == fields - set(GROWABLE_FIELDS)
    base = TrainConfig()
    prints = {base.fingerprint}
    for name, value in TARGET_FOLLOWING.items():
        prints.add(dataclasses.replace(base, **{name: value}).fingerprint)
    mission = TrainConfig("mission", "all", mission_path="random", path_seed=7)
    prints.add(mission.fingerprint)
    for name, value in MISSION.items():
        changed = {"mission_path": value, "path_seed": None} if name == "mission_path" else {}
        prints.add(dataclasses.replace(mission, **(changed or {name: value})).fingerprint)
    assert len(prints) == 1 + len(TARGET_FOLLOWING) + 1 + len(MISSION)


def test_trials_and_episodes_and_the_spelling_of_overrides_leave_it_alone():
    base = TrainConfig(learner_overrides={"hidden": [8, 8]})
    assert dataclasses.replace(base, trials=2, episodes=3).fingerprint == base.fingerprint
    spelt = dataclasses.replace(base, learner_overrides={"hidden": (8, 8)})
    assert spelt.fingerprint == base.fingerprint


def test_trial_seeds_and_episode_streams_are_those_of_every_run_so_far():
    cfg = TrainConfig(seed=3)
    assert [seed_of_trial(cfg, k) for k in (0, 1)] == [1576890651, 457190280]
    assert episode_rng(1576890651, 1).integers(2**62) == 2777954972918818965


def _tiny(**kw) -> TrainConfig:
    return TrainConfig(
        "obstacle-avoidance", "all", **{"trials": 2, "episodes": 1, "iterations": 4, **kw}
    )


def _spec(path):
    return json.loads(path.read_text())


def test_a_run_writes_its_spec_beside_convergence_and_every_checkpoint(tmp_path):
    cfg = _tiny()
    train(cfg, tmp_path)
    for path in (
        tmp_path / SPEC_FILE,
        tmp_path / "trials" / "trial_00.spec.json",
        tmp_path / "trials" / "trial_01.spec.json",
    ):
        record = _spec(path)
        assert record["fingerprint"] == cfg.fingerprint and record["spec"] == cfg.to_dict()
        assert record["fingerprinted"] == json.loads(json.dumps(cfg.fingerprinted()))
    mission = TrainConfig("mission", "all", trials=1, episodes=1, iterations=3)
    run_trial(mission, 0, tmp_path / "mission")
    record = _spec(tmp_path / "mission" / "trials" / "trial_00" / SPEC_FILE)
    assert record["fingerprint"] == mission.fingerprint


def test_a_resume_of_another_spec_is_refused_naming_the_fields(tmp_path):
    train(_tiny(), tmp_path)
    train(_tiny(trials=3, episodes=2), tmp_path)  # growing is resuming
    with pytest.raises(ValueError, match="another configuration") as err:
        train(_tiny(trials=3, episodes=2, seed=1, learner_overrides={"gamma": 0.8}), tmp_path)
    assert "seed: 0 -> 1" in str(err.value)
    assert "learner_overrides.gamma: absent -> 0.8" in str(err.value)
    with pytest.raises(ValueError, match=r"trials: 3 -> 2 \(fewer\)"):
        train(_tiny(trials=2, episodes=2), tmp_path)
    # A trial checkpoint is checked on its own too (run_trial without train).
    with pytest.raises(ValueError, match="iterations: 4 -> 5"):
        run_trial(_tiny(episodes=3, iterations=5), 0, tmp_path)
    (tmp_path / SPEC_FILE).write_text("{")
    with pytest.raises(ValueError, match="not a readable spec file"):
        train(_tiny(trials=3, episodes=2), tmp_path)


def test_a_run_folder_without_spec_files_resumes_through_its_train_config(tmp_path):
    """Runs written before spec.json: convergence.json's train_config decides, as before."""
    train(_tiny(trials=1), tmp_path)
    for path in (tmp_path / SPEC_FILE, tmp_path / "trials" / "trial_00.spec.json"):
        path.unlink()
    assert resume_conflict(tmp_path, _tiny(trials=2, episodes=2)) is None
    assert resume_conflict(tmp_path, _tiny(trials=1, seed=5)) == "seed: 0 -> 5"
    grown = train(_tiny(trials=2, episodes=2), tmp_path)
    assert all(len(t["episode_rewards"]) == 2 for t in grown["trials"])
    assert _spec(tmp_path / SPEC_FILE)["spec"] == _tiny(trials=2, episodes=2).to_dict()
    assert resume_conflict(tmp_path / "empty", _tiny()) is None
