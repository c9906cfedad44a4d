"""The lean learning core: one place that checks the learner's configuration, the switches
removed from it (old files still load, a removed switch that was on is refused), the shipped
weights read bit for bit, and the factored learner built from the learner's public parts."""

from __future__ import annotations

import ast
import io
import json
import math
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from odin_mj.apps.trial import TrainConfig
from odin_mj.behavior.behaviors import ObstacleAvoidanceBehavior, TargetFollowingBehavior
from odin_mj.learning.checkpoint import WeightsError, read_checkpoint, write_checkpoint
from odin_mj.learning.config import REMOVED_FIELDS, NQLConfig, json_fields
from odin_mj.learning.learner import NeuralQLearner
from odin_mj.learning.presets import LEARNER_PRESETS, learner_config

REPO = Path(__file__).resolve().parents[1]
WEIGHTS = REPO / "odin_mj" / "weights"
SHIPPED = {
    "target_following.ckpt": TargetFollowingBehavior,
    "obstacle_avoidance.ckpt": ObstacleAvoidanceBehavior,
}

#: (field, bad JSON value, what the message says): one of each way a value can be wrong.
BAD = [
    ("alpha", -1, "alpha must lie in (0, 10]"),
    ("alpha", math.nan, "alpha must be a finite number"),
    ("alpha", True, "alpha must be a finite number"),
    ("alpha", "fast", "alpha must be a finite number"),
    ("gamma", 1.0, "gamma must lie in [0, 1)"),
    ("gamma", [0.9], "gamma must be a finite number"),
    ("epsilon", 1.5, "epsilon must lie in [0, 1]"),
    ("n_actions", 4, "n_actions must be odd"),
    ("n_actions", 21.0, "n_actions must be an integer"),
    ("n_actions", True, "n_actions must be an integer"),
    ("n_actions", 2001, "n_actions must lie in [3, 1001]"),
    ("hidden", [0], "hidden must lie in [1, 512]"),
    ("hidden", [1.5], "hidden must be a non-empty tuple of ints"),
    ("hidden", [], "hidden must be a non-empty tuple of ints"),
    ("hidden", "x", "hidden must be a non-empty tuple of ints"),
    ("hidden", [True, 2], "hidden must be a non-empty tuple of ints"),
    ("input_range", [3.0, -0.3], "input_range must lie in (0, inf)"),
    ("adam_betas", [0.9, 1.0], "adam_betas must lie in [0, 0.999999]"),
    ("adam_betas", [0.9], "adam_betas must be a tuple of 2 floats"),
    ("replay_size", 10**12, "replay_size must lie in [0, 1e+06]"),
    ("replay_batch", 0, "replay_batch must lie in [1, 1024]"),
    ("updates_per_step", 0, "updates_per_step must lie in [1, 64]"),
    ("target_period", -1, "target_period must lie in [0, 1e+09]"),
    ("learning_rate", 0, "learning_rate must lie in (0, 10]"),
    ("init_preactivation", 0.0, "init_preactivation must lie in (0, 100]"),
    ("action_gap", 1.0, "action_gap must lie in [0, 1)"),
    ("replay_priority", -0.1, "replay_priority must lie in [0, inf)"),
    ("lr_decay_updates", -1, "lr_decay_updates must lie in [0, inf)"),
    ("saturation_penalty", math.inf, "saturation_penalty must be a finite number"),
    ("recycle_std", 0.0, "recycle_std must lie in (0, 1)"),
    ("recycle_samples", 0, "recycle_samples must lie in [1, inf)"),
    ("input_scaling", 2, "input_scaling must be true or false"),
    ("mirror_symmetric", "yes", "mirror_symmetric must be true or false"),
    ("optimizer", "rmsprop", "optimizer must be one of ('sgd', 'adam')"),
    ("network_per", "dofs", "network_per must be one of ('dof', 'behavior')"),
    ("learning_rate", "0.1", "learning_rate must be a finite number"),
]


def _python(value: Any) -> Any:
    """A JSON value as a Python caller would pass it (lists as tuples)."""
    return tuple(value) if isinstance(value, list) else value


# -- one place checks the configuration ------------------------------------------------------
@pytest.mark.parametrize(("name", "value", "says"), BAD, ids=[f"{n}={v!r}" for n, v, _ in BAD])
def test_every_way_in_is_checked_by_nqlconfig_alone(name: str, value: Any, says: str) -> None:
    """A bad value is refused with the same ValueError whether the config is built in Python,
    from JSON overrides (the preset function, ``with_overrides``), from a checkpoint's dict or
    by a training run's spec: all of them end in ``NQLConfig.__post_init__``."""
    with pytest.raises(ValueError, match=f"^{re.escape(says)}"):
        NQLConfig.paper(**{name: _python(value)})
    base = NQLConfig.paper()
    routes = {
        "preset": lambda: learner_config("paper", "target_following", **{name: value}),
        "with_overrides": lambda: base.with_overrides(**{name: value}),
        "from_dict": lambda: NQLConfig.from_dict({**base.to_dict(), name: value}),
        "train": lambda: TrainConfig(learner="paper", learner_overrides={name: value}),
    }
    messages = {}
    for route, make in routes.items():
        with pytest.raises(ValueError, match=f"^{re.escape(says)}") as caught:
            make()
        messages[route] = str(caught.value)
    assert len(set(messages.values())) == 1, messages  # one check, one message


def test_json_overrides_become_fields_and_unknown_names_are_refused() -> None:
    cfg = learner_config("sonql-gap", "obstacle_avoidance", hidden=[8, 8], adam_betas=[0.8, 0.9])
    assert cfg.hidden == (8, 8) and cfg.adam_betas == (0.8, 0.9)
    assert cfg == NQLConfig.paper("obstacle_avoidance").with_overrides(
        **{**cfg.to_dict(), "input_range": [4.0]}
    )
    assert NQLConfig.from_dict(cfg.to_dict()) == cfg
    assert json_fields({"hidden": [4, 2], "alpha": 0.5}) == {"hidden": (4, 2), "alpha": 0.5}
    with pytest.raises(ValueError, match=r"unknown learner overrides \['hiden', 'warp'\]"):
        json_fields({"warp": 9, "hiden": [4], "alpha": 0.1})
    with pytest.raises(ValueError, match="unknown learner overrides"):
        TrainConfig(learner_overrides={"warp": 9})
    with pytest.raises(ValueError, match="unknown learner"):
        learner_config("oracle", "target_following")
    with pytest.raises(ValueError, match="unknown Table preset"):
        learner_config("paper", "table_iii")


def test_the_apps_hold_no_copy_of_the_learner_checks() -> None:
    """No module outside the learning core reads NQLConfig's fields to check values."""
    for path in (REPO / "odin_mj" / "apps").rglob("*.py"):
        names = {
            node.id for node in ast.walk(ast.parse(path.read_text())) if isinstance(node, ast.Name)
        }
        assert not names & {"_OVERRIDE_RANGES", "_check_learner_overrides"}, path


def test_every_shipped_preset_is_valid_for_both_tables() -> None:
    for name, factory in LEARNER_PRESETS.items():
        for table in ("target_following", "obstacle_avoidance"):
            cfg = factory(table)
            assert NQLConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg, name


# -- removed switches ------------------------------------------------------------------------
def test_a_removed_switch_at_its_default_is_dropped_and_at_another_value_refused() -> None:
    cfg = learner_config("sonql-sat", "target_following")
    old = {**cfg.to_dict(), **{k: v for k, v in REMOVED_FIELDS.items() if k != "activation"}}
    assert NQLConfig.from_dict(old) == cfg
    on = {
        "hidden_activation": "tanh",
        "init_range": 1.0,
        "init_q": 10.0,
        "q_scale": 10.0,
        "replay_replace": "nearest",
        "target_tau": 0.01,
        "double_q": True,
        "td_clip": 1.0,
        "bootstrap": "expected",
        "weight_decay": 0.001,
        "output_bias_rate": 10.0,
        "recycle_slope": 0.025,
        "recycle_max_q_spread": 0.04,
        "activation": "tanh",
    }
    assert set(on) == set(REMOVED_FIELDS)
    for name, value in on.items():
        with pytest.raises(ValueError, match=f"{name}=.* was removed from the learning core"):
            NQLConfig.from_dict({**cfg.to_dict(), name: value})
        with pytest.raises(ValueError, match=f"{name}=.* was removed"):
            learner_config("sonql-sat", "target_following", **{name: value})
    assert not set(REMOVED_FIELDS) & set(cfg.to_dict())  # new files do not write them
    # 0 is not False: a bool switch is read only as a bool
    with pytest.raises(ValueError, match="double_q=0 was removed"):
        NQLConfig.from_dict({**cfg.to_dict(), "double_q": 0})


def _rewrite_configs(path: Path, out: Path, change: dict[str, Any]) -> None:
    """``path``'s payload with ``change`` merged into every config dict, written to ``out``."""

    def walk(node: Any) -> Any:
        if isinstance(node, dict):
            return {k: ({**v, **change} if k == "config" else walk(v)) for k, v in node.items()}
        if isinstance(node, list):
            return [walk(v) for v in node]
        return node

    write_checkpoint(out, walk(read_checkpoint(path)))


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_a_checkpoint_with_a_removed_switch_on_is_refused_naming_it(
    name: str, tmp_path: Path
) -> None:
    cls = SHIPPED[name]
    at_default = tmp_path / "default.ckpt"
    _rewrite_configs(WEIGHTS / name, at_default, {"q_scale": 1.0, "target_tau": 0.0})
    cls.load(at_default)  # a file written before the removal, the switches off: reads
    on = tmp_path / "on.ckpt"
    _rewrite_configs(WEIGHTS / name, on, {"q_scale": 10.0})
    with pytest.raises(WeightsError, match=r"q_scale=10\.0 was removed from the learning core"):
        cls.load(on)
    learner_state = read_checkpoint(on)["learners"]["x"]
    with pytest.raises(WeightsError, match=r"\[x\].*q_scale=10\.0 was removed"):
        NeuralQLearner.from_checkpoint(learner_state, source=f"{on} [x]")


# -- the shipped weights, bit for bit --------------------------------------------------------
def _members(path: Path) -> tuple[dict[str, Any], dict[str, bytes]]:
    """A checkpoint file's header.json (decoded) and its raw .npy members, read with zipfile
    alone (the format's specification, odin_mj/learning/checkpoint.py)."""
    with zipfile.ZipFile(io.BytesIO(path.read_bytes()[23 + 65 :])) as archive:
        header = json.loads(archive.read("header.json"))
        npy = {n[: -len(".npy")]: archive.read(n) for n in archive.namelist() if n != "header.json"}
    return header, npy


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_weights_load_bit_for_bit_and_resave_their_arrays_unchanged(
    name: str, tmp_path: Path
) -> None:
    behavior, metadata = SHIPPED[name].load(WEIGHTS / name)
    header, npy = _members(WEIGHTS / name)
    assert len(behavior.learners) == 3
    for dof, learner in zip("xyz", (behavior.learners[d] for d in (0, 1, 2)), strict=True):
        state = learner.checkpoint()
        arrays = {
            **{f"network/{i}": w for i, w in enumerate(learner.weights())},
            "target": state["target"],
            "adam/m": state["adam"]["m"],
            "adam/v": state["adam"]["v"],
        }
        for key, arr in arrays.items():
            stored = np.load(io.BytesIO(npy[f"learners/{dof}/{key}"]), allow_pickle=False)
            assert (arr.dtype, arr.shape) == (stored.dtype, stored.shape), key
            assert arr.tobytes() == stored.tobytes(), key
        saved = header["payload"]["learners"][dof]
        assert learner.rng.bit_generator.state == saved["rng_state"]
        assert learner.n_updates == saved["n_updates"] and learner._opt.t == saved["adam"]["t"]
    # Saved again: every array member byte for byte the same; the header the file's own with
    # each config as NQLConfig reads it (the removed fields, all at their defaults, left out;
    # the fields added since at their defaults) and the learners' recycled-unit count, which
    # the files were written before, added.
    again = tmp_path / name
    behavior.save(again, metadata, include_replay=False)
    header2, npy2 = _members(again)
    assert npy2 == npy
    payload, payload2 = header["payload"], header2["payload"]
    for old, new in [(payload, payload2)] + [
        (payload["learners"][d], payload2["learners"][d]) for d in "xyz"
    ]:
        kept = {k: v for k, v in old["config"].items() if k not in REMOVED_FIELDS}
        assert {k: new["config"][k] for k in kept} == kept  # no value read changed
        assert new["config"] == NQLConfig.from_dict(old["config"]).to_dict()
        assert list(new["config"]) == list(NQLConfig.__dataclass_fields__)
    learners2 = payload2["learners"]
    assert {d: learners2[d].pop("n_recycled") for d in "xyz"} == dict.fromkeys("xyz", 0)

    def without_configs(node: Any) -> Any:
        if isinstance(node, dict):
            return {k: without_configs(v) for k, v in node.items() if k != "config"}
        return node

    assert without_configs(header2) == without_configs(header)
    # and a file the new code wrote is its own fixed point
    SHIPPED[name].load(again)[0].save(tmp_path / "third.ckpt", metadata, include_replay=False)
    assert (tmp_path / "third.ckpt").read_bytes() == again.read_bytes()


# -- the factored learner uses the public parts only -----------------------------------------
def test_the_factored_learner_reaches_no_private_part_of_the_learner() -> None:
    """Every attribute odin_mj/learning/factored.py reads or writes with a leading underscore
    is one it defines itself (its own helpers), none of NeuralQLearner's."""
    tree = ast.parse((REPO / "odin_mj" / "learning" / "factored.py").read_text())
    used = {
        node.attr
        for node in ast.walk(tree)
        if isinstance(node, ast.Attribute)
        and node.attr.startswith("_")
        and not node.attr.startswith("__")
    }
    own = {node.name for node in ast.walk(tree) if isinstance(node, ast.FunctionDef)} | {
        t.attr
        for node in ast.walk(tree)
        if isinstance(node, ast.Assign)
        for t in node.targets
        if isinstance(t, ast.Attribute)
    }
    assert used and used <= own, used - own
    learner = NeuralQLearner(2, NQLConfig.sonql(), 0)
    learner_private = {
        n for n in (*vars(NeuralQLearner), *vars(learner)) if n.startswith("_") and n[1] != "_"
    }
    assert not used & learner_private
