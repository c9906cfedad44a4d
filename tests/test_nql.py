"""Neural Q-learning (section III, Figs. 4-5): arithmetic, convergence, determinism, checkpoints."""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from odin_mj.learning.checkpoint import MAGIC, WeightsError, read_checkpoint, write_checkpoint
from odin_mj.learning.config import NQLConfig
from odin_mj.learning.learner import NeuralQLearner, init_ranges, upgrade_payload
from odin_mj.learning.network import MLP

try:  # torch is the reference the numpy network is checked against; the package needs none
    import torch

    torch.set_num_threads(1)
except ImportError:
    torch = None
needs_torch = pytest.mark.skipif(torch is None, reason="torch (the autograd reference) missing")

REPO = Path(__file__).resolve().parents[1]
WEIGHTS = REPO / "odin_mj" / "weights"

PAPER = NQLConfig.paper()
SONQL = NQLConfig.sonql()
# Every switch of the torch comparison learner on at once, so checkpoints and determinism
# cover all the learner's state.
EVERYTHING = NQLConfig.paper(
    input_scaling=True,
    replay_size=64,
    replay_priority=0.6,
    updates_per_step=2,
    target_period=7,
    action_gap=0.3,
    optimizer="adam",
    learning_rate=0.003,
    lr_decay_updates=50,
)
CONFIGS = [PAPER, SONQL, EVERYTHING]
IDS = ["paper", "sonql", "everything"]
# Unit recycling too (not in the torch comparison learner); a loose threshold so it fires.
RECYCLING = dataclasses.replace(EVERYTHING, recycle_period=20, recycle_std=0.3)
# The mirror-symmetric network (not in the torch comparison learner) with the replayed recipe.
MIRROR = dataclasses.replace(EVERYTHING, mirror_symmetric=True)


def random_transitions(n: int, seed: int = 1) -> list[tuple[np.ndarray, float, float, np.ndarray]]:
    rng = np.random.default_rng(seed)
    scale = np.array(PAPER.input_range)
    return [
        (
            rng.uniform(-1, 1, 2) * scale,
            float(rng.uniform(-1, 1)),
            float(rng.choice([-1.0, 0.0, 1.0])),
            rng.uniform(-1, 1, 2) * scale,
        )
        for _ in range(n)
    ]


def train(learner: NeuralQLearner, transitions: list) -> None:
    for s, a, r, s2 in transitions:
        learner.act(s)  # exercise the learner's generator as a mission would
        learner.update(s, a, r, s2)


def assert_same_tree(a: Any, b: Any, where: str = "") -> None:
    """Equal trees; arrays bitwise (dtype, shape and every byte)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        assert isinstance(a, np.ndarray) and isinstance(b, np.ndarray), where
        assert (a.dtype, a.shape) == (b.dtype, b.shape), where
        assert a.tobytes() == b.tobytes(), where
    elif isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), where
        for k in a:
            assert_same_tree(a[k], b[k], f"{where}/{k}")
    elif isinstance(a, (list, tuple)):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same_tree(x, y, f"{where}/{i}")
    else:
        assert type(a) is type(b) and a == b, (where, a, b)


def assert_same_learner(a: NeuralQLearner, b: NeuralQLearner) -> None:
    """Bit for bit the same state: weights, target network, optimiser (Adam's step count and
    moments), update count, RNG state and replay database."""
    for wa, wb in zip(a.weights(), b.weights(), strict=True):
        assert wa.tobytes() == wb.tobytes()
    assert a.rng.bit_generator.state == b.rng.bit_generator.state
    assert a.n_updates == b.n_updates
    if a.config.optimizer == "adam":
        assert a._opt.t == b._opt.t and a._opt.t > 0
        assert a._opt.m.tobytes() == b._opt.m.tobytes()
        assert a._opt.v.tobytes() == b._opt.v.tobytes()
    # checkpoint() holds every piece of state (the lines above name the main ones)
    assert_same_tree(a.checkpoint(), b.checkpoint())


# -- configuration ---------------------------------------------------------------------------
def test_paper_presets_match_tables() -> None:
    tf, oa = NQLConfig.paper("target_following"), NQLConfig.paper("obstacle_avoidance")
    assert (tf.hidden, tf.input_range) == ((4, 2), (3.0, 0.3))  # Table II
    assert (oa.hidden, oa.input_range) == ((5, 3), (4.0,))  # Table I
    for cfg in (tf, oa):
        assert (cfg.alpha, cfg.gamma, cfg.epsilon) == (0.1, 0.9, 0.2)
        assert not cfg.input_scaling and cfg.replay_size == 0 and cfg.optimizer == "sgd"
        assert cfg.target_period == 0 and cfg.action_gap == 0.0
    assert NeuralQLearner(2, tf).actions[1] - NeuralQLearner(2, tf).actions[0] == pytest.approx(0.1)


@pytest.mark.parametrize("preset", ["sonql-sgd", "sonql-recycle", "sonql-sat"])
def test_sgd_presets_keep_the_tables_networks_and_sgd(preset: str) -> None:
    from odin_mj.learning.presets import learner_config

    tf = learner_config(preset, "target_following")
    oa = learner_config(preset, "obstacle_avoidance")
    assert (tf.hidden, oa.hidden) == ((4, 2), (5, 3))  # Tables II and I
    for cfg in (tf, oa):
        assert (cfg.optimizer, cfg.alpha, cfg.gamma, cfg.epsilon) == ("sgd", 0.1, 0.9, 0.2)
        assert not cfg.input_scaling
        assert (cfg.replay_size, cfg.updates_per_step, cfg.target_period) == (10000, 4, 100)
        assert cfg.action_gap == 0.5
        recycling = preset == "sonql-recycle"
        assert (cfg.recycle_period, cfg.lr_decay_updates) == ((100, 20000) if recycling else (0, 0))
        penalised = preset == "sonql-sat"
        assert (cfg.saturation_penalty, cfg.saturation_margin) == (
            (0.01, 3.0) if penalised else (0.0, 4.0)
        )


def test_config_dict_round_trip() -> None:
    for cfg in (*CONFIGS, NQLConfig.paper("obstacle_avoidance")):
        assert NQLConfig.from_dict(cfg.to_dict()) == cfg
    # Configs written before the rename and before the removal (shipped weights, old runs'
    # convergence.json) hold "activation" or "hidden_activation" at "logistic": dropped.
    for key in ("activation", "hidden_activation"):
        assert NQLConfig.from_dict({**EVERYTHING.to_dict(), key: "logistic"}) == EVERYTHING
        with pytest.raises(ValueError, match=f"{key}='tanh' was removed"):
            NQLConfig.from_dict({**EVERYTHING.to_dict(), key: "tanh"})
    with pytest.raises(ValueError, match="unknown"):
        NQLConfig.from_dict({**PAPER.to_dict(), "momentum": 0.9})
    with pytest.raises(ValueError, match="odd"):
        NQLConfig(n_actions=20)


def test_initial_preactivations_sit_between_linear_and_saturated_zones() -> None:
    rng = np.random.default_rng(0)
    rms = []
    for seed in range(200):
        learner = NeuralQLearner(2, PAPER, seed)
        x = np.column_stack(
            [rng.uniform(-3, 3, 64), rng.uniform(-0.3, 0.3, 64), rng.uniform(-1, 1, 64)]
        )
        z = x @ learner.weights()[0].T + learner.weights()[1]
        rms.append(np.sqrt(np.mean(z**2)))
    assert np.mean(rms) == pytest.approx(PAPER.init_preactivation, rel=0.15)
    assert init_ranges(PAPER)[0] == pytest.approx(2.0 * np.sqrt(3.0 / (3.0 + 0.03 + 1 / 3 + 1)))


# -- arithmetic ------------------------------------------------------------------------------
def torch_forward(params: list[Any], x: Any) -> Any:
    """The reference network written in torch: sigmoid hidden layers, linear out."""
    h = x
    for i in range(0, len(params) - 2, 2):
        h = torch.sigmoid(h @ params[i].T + params[i + 1])
    return h @ params[-2].T + params[-1]


@needs_torch
@pytest.mark.parametrize("cfg", CONFIGS, ids=IDS)
def test_numpy_forward_matches_torch(cfg: NQLConfig) -> None:
    learner = NeuralQLearner(2, cfg, seed=3)
    train(learner, random_transitions(50))
    params = [torch.from_numpy(w) for w in learner.weights()]
    state = np.array([1.2, -0.1])
    scaled = state / np.array(cfg.input_range) if cfg.input_scaling else state
    x = torch.from_numpy(np.column_stack([np.tile(scaled, (cfg.n_actions, 1)), learner.actions]))
    q_torch = torch_forward(params, x)[:, 0].numpy()
    # The batched pass over the action set runs in float32 (MLP.q_action_set); the Q of one
    # sampled action (``q``, the gradient path) in float64.
    np.testing.assert_allclose(learner.q_values(state), q_torch, rtol=1e-5, atol=1e-5)
    x1 = torch.tensor([[*scaled, 0.37]], dtype=torch.float64)
    assert learner.q(state, 0.37) == pytest.approx(
        float(torch_forward(params, x1)[0, 0]), abs=1e-12
    )


@needs_torch
def test_backprop_matches_torch_autograd() -> None:
    """MLP.forward and MLP.backprop against torch autograd on a batch and an arbitrary loss."""
    rng = np.random.default_rng(0)
    net = MLP(4, (5, 3))
    flat = rng.normal(size=net.n_params)
    params = net.views(flat)
    x = rng.normal(size=(7, 4))
    weights = rng.normal(size=(7, 1))  # loss = sum(weights * Q^2) / 2: dL/dQ = weights * Q
    acts = net.forward(params, x)
    grads = net.views(np.zeros(net.n_params))
    net.backprop(params, acts, weights * acts[-1], grads)
    ref = [torch.from_numpy(p.copy()).requires_grad_(True) for p in params]
    q = torch_forward(ref, torch.from_numpy(x))
    (0.5 * (torch.from_numpy(weights) * q * q).sum()).backward()
    np.testing.assert_allclose(acts[-1], q.detach().numpy(), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(net.output(params, x), q.detach().numpy()[:, 0], atol=1e-13)
    for g, p in zip(grads, ref, strict=True):
        np.testing.assert_allclose(g, p.grad.numpy(), rtol=1e-12, atol=1e-13)


@needs_torch
def test_the_saturation_penalty_gradient_matches_torch_autograd() -> None:
    """backprop's ``saturation`` term: the gradient of c * mean over rows of the sum over
    hidden units of max(|z| - m, 0)^2 (z the pre-activation), added to the loss's."""
    rng = np.random.default_rng(1)
    net = MLP(4, (5, 3))
    flat = 2.0 * rng.normal(size=net.n_params)  # large weights: many units beyond the margin
    params = net.views(flat)
    x = 2.0 * rng.normal(size=(9, 4))
    weights = rng.normal(size=(9, 1))
    c, m = 0.3, 1.5
    acts = net.forward(params, x)
    grads = net.views(np.zeros(net.n_params))
    net.backprop(params, acts, weights * acts[-1], grads, saturation=(c, m))
    ref = [torch.from_numpy(p.copy()).requires_grad_(True) for p in params]
    h, penalty = torch.from_numpy(x), 0.0
    for i in range(0, len(ref) - 2, 2):
        z = h @ ref[i].T + ref[i + 1]
        penalty = penalty + (torch.clamp(z.abs() - m, min=0.0) ** 2).sum()
        h = torch.sigmoid(z)
    q = h @ ref[-2].T + ref[-1]
    loss = 0.5 * (torch.from_numpy(weights) * q * q).sum() + c * penalty / len(x)
    loss.backward()
    assert float(penalty.detach()) > 1.0  # the case exercises the penalty
    np.testing.assert_allclose(
        net.saturation_penalty(acts, m).sum(), float(penalty.detach()), rtol=1e-9, atol=1e-12
    )
    for g, p in zip(grads, ref, strict=True):
        np.testing.assert_allclose(g, p.grad.numpy(), rtol=1e-7, atol=1e-10)


def test_the_saturation_penalty_is_off_by_default_and_validated() -> None:
    before, plain = _one_step(PAPER)
    _, off = _one_step(NQLConfig.paper(saturation_penalty=0.0))
    _, on = _one_step(NQLConfig.paper(saturation_penalty=1.0, saturation_margin=0.0))
    for w_plain, w_off in zip(plain, off, strict=True):
        np.testing.assert_array_equal(w_plain, w_off)
    assert any(not np.array_equal(a, b) for a, b in zip(plain, on, strict=True))
    for bad in ({"saturation_penalty": -0.1}, {"saturation_margin": float("nan")}):
        with pytest.raises(ValueError, match="saturation_"):
            NQLConfig.paper(**bad)


@needs_torch
@pytest.mark.parametrize("cfg", CONFIGS, ids=IDS)
def test_torch_benchmark_learner_learns_the_same(cfg: NQLConfig) -> None:
    """The torch learner that the costs are measured against (learner_bench) computes the
    same learning steps: float64 weights agree to the float32 action-set pass's error (and
    Adam's epsilon, which torch adds after the bias correction)."""
    from learner_bench import TorchQLearner

    ours, theirs = NeuralQLearner(2, cfg, 5), TorchQLearner(2, cfg, 5, "float64")
    for s, a, r, s2 in random_transitions(40):
        ours.update(s, a, r, s2)
        theirs.update(s, a, r, s2)
    for w, v in zip(ours.weights(), theirs.weights(), strict=True):
        np.testing.assert_allclose(w, v, atol=1e-4)


@needs_torch
def test_update_is_one_sgd_step_on_half_squared_td_error() -> None:
    learner = NeuralQLearner(2, PAPER, seed=4)
    s, a, r, s2 = np.array([0.4, 0.05]), 0.37, 1.0, np.array([0.2, -0.02])
    reference = [torch.from_numpy(w).requires_grad_(True) for w in learner.weights()]
    target = r + PAPER.gamma * learner.q_values(s2).max()
    q = torch_forward(reference, torch.tensor([[*s, a]], dtype=torch.float64))[0, 0]
    (0.5 * (target - q) ** 2).backward()
    td = learner.update(s, a, r, s2)
    assert td == pytest.approx(float(target - q.detach()))
    for p, ref in zip(learner.weights(), reference, strict=True):
        np.testing.assert_allclose(p, (ref - PAPER.alpha * ref.grad).detach().numpy(), atol=1e-13)


@needs_torch
@pytest.mark.parametrize("gap", [0.0, 0.5])
def test_mirror_symmetric_update_is_one_sgd_step_on_the_mirrored_mean(gap: float) -> None:
    # Q(s, a) = (f(s, a) + f(-s, -a)) / 2; the step is SGD on 0.5 TD^2 through both halves,
    # the bootstrap and the action gap taken on the symmetric Q too (no target network here).
    cfg = NQLConfig.paper(mirror_symmetric=True, action_gap=gap)
    learner = NeuralQLearner(2, cfg, seed=4)
    s, a, r, s2 = np.array([0.4, 0.05]), 0.37, 1.0, np.array([0.2, -0.02])
    reference = [torch.from_numpy(w).requires_grad_(True) for w in learner.weights()]
    x = torch.tensor([[*s, a]], dtype=torch.float64)
    q = 0.5 * (torch_forward(reference, x) + torch_forward(reference, -x))[0, 0]
    assert float(q.detach()) == pytest.approx(learner.q(s, a), abs=1e-13)
    assert learner.q(-s, -a) == pytest.approx(learner.q(s, a), abs=1e-13)
    target = r + cfg.gamma * learner.q_values(s2).max()
    target -= gap * (learner.q_values(s).max() - float(q.detach()))
    (0.5 * (target - q) ** 2).backward()
    td = learner.update(s, a, r, s2)
    assert td == pytest.approx(float(target - q.detach()), abs=1e-6)
    for p, ref in zip(learner.weights(), reference, strict=True):
        np.testing.assert_allclose(p, (ref - cfg.alpha * ref.grad).detach().numpy(), atol=1e-7)


def test_mirror_symmetric_learner_holds_one_sides_lesson_on_the_other() -> None:
    # Transitions on one side only (error > 0), rewarded for pushing the error down. The plain
    # network learns nothing about the other side; the mirror-symmetric one acts there as the
    # mirror of what it learnt, Q(s, a) = Q(-s, -a) and greedy(-s) = -greedy(s).
    rng = np.random.default_rng(3)
    data = []
    for _ in range(600):
        s = np.array([rng.uniform(0.2, 3.0), rng.uniform(-0.3, 0.3)])
        a = float(rng.uniform(-1, 1))
        s2 = np.array([s[0] + 0.3 * a, a * 0.3])
        data.append((s, a, 1.0 if abs(s2[0]) < abs(s[0]) else -1.0, s2))
    plain_cfg = NQLConfig.sonql(hidden=(16, 16), action_gap=0.5)
    mirror = NeuralQLearner(2, dataclasses.replace(plain_cfg, mirror_symmetric=True), seed=2)
    plain = NeuralQLearner(2, plain_cfg, seed=2)
    train(mirror, data)
    train(plain, data)
    probes = [np.array([rng.uniform(0.5, 3.0), rng.uniform(-0.3, 0.3)]) for _ in range(40)]
    for s in probes:
        np.testing.assert_allclose(mirror.q_values(-s), mirror.q_values(s)[::-1], atol=1e-5)
        assert mirror.greedy(s) < 0 and mirror.greedy(-s) == pytest.approx(-mirror.greedy(s))
        assert plain.greedy(s) < 0  # both learnt the side they saw
    asymmetry = max(np.abs(plain.q_values(-s) - plain.q_values(s)[::-1]).max() for s in probes)
    assert asymmetry > 0.1  # the plain network's other side is whatever its weights say


@pytest.mark.parametrize("table", ["target_following", "obstacle_avoidance"])
def test_sonql_mirror_is_sonql_gap_with_the_mirror_symmetric_network(table: str) -> None:
    from odin_mj.learning.presets import learner_config

    mirror = learner_config("sonql-mirror", table)
    assert mirror == learner_config("sonql-gap", table, mirror_symmetric=True)
    assert mirror.mirror_symmetric and not learner_config("sonql-gap", table).mirror_symmetric


def test_mirror_symmetric_is_checked() -> None:
    with pytest.raises(ValueError, match="true or false"):
        NQLConfig.sonql(mirror_symmetric="yes")
    with pytest.raises(ValueError, match="per-DOF"):
        NQLConfig.sonql(mirror_symmetric=True, network_per="behavior")
    assert NQLConfig.from_dict(NQLConfig.sonql(mirror_symmetric=True).to_dict()).mirror_symmetric
    # configs written before the field existed read as the plain network
    old = NQLConfig.sonql().to_dict()
    del old["mirror_symmetric"]
    assert NQLConfig.from_dict(old) == NQLConfig.sonql()


def test_update_accepts_applied_continuous_action_off_the_action_set() -> None:
    learner = NeuralQLearner(2, PAPER, seed=5)
    before = learner.q([0.5, 0.0], 0.337)
    for _ in range(30):
        learner.update([0.5, 0.0], 0.337, 1.0, [0.5, 0.0])
    assert learner.q([0.5, 0.0], 0.337) > before


def test_epsilon_greedy_explores_at_rate_epsilon() -> None:
    learner = NeuralQLearner(2, PAPER, seed=6)
    state = np.array([1.0, 0.0])
    greedy = learner.greedy(state)
    acts = np.array([learner.act(state) for _ in range(4000)])
    # Random actions hit the greedy one 1/21 of the time, so off-greedy = epsilon * 20/21.
    assert np.mean(acts != greedy) == pytest.approx(0.2 * 20 / 21, abs=0.02)
    assert all(learner.act(state, explore=False) == greedy for _ in range(50))


# -- learning --------------------------------------------------------------------------------
@pytest.mark.parametrize(("cfg_name", "n_updates"), [("paper", 6000), ("sonql", 1500)])
def test_learns_to_push_point_mass_toward_zero(cfg_name: str, n_updates: int) -> None:
    """1-D point mass x' = x + 0.25 a, reward +1 within 0.2 of 0, -1 beyond 0.7: the optimal
    greedy action has the opposite sign of x wherever |x| >= 0.3. Transitions are sampled
    uniformly (exploring starts), so only the learner is under test."""
    base = dict(input_range=(1.0,), hidden=(4, 2))
    cfg = getattr(NQLConfig, cfg_name)(**base)
    learner = NeuralQLearner(1, cfg, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(n_updates):
        x = rng.uniform(-1.0, 1.0)
        a = float(rng.choice(learner.actions))
        x2 = float(np.clip(x + 0.25 * a, -1.0, 1.0))
        r = 1.0 if abs(x2) <= 0.2 else (-1.0 if abs(x2) > 0.7 else 0.0)
        learner.update([x], a, r, [x2])
    for x in (-0.9, -0.6, -0.3, 0.3, 0.6, 0.9):
        assert np.sign(learner.greedy([x])) == -np.sign(x), (x, learner.q_values([x]))


# -- determinism and checkpoints -------------------------------------------------------------
@pytest.mark.parametrize("cfg", CONFIGS, ids=IDS)
def test_same_seed_gives_identical_weights(cfg: NQLConfig) -> None:
    data = random_transitions(200)
    a, b, c = NeuralQLearner(2, cfg, 7), NeuralQLearner(2, cfg, 7), NeuralQLearner(2, cfg, 8)
    train(a, data)
    train(b, data)
    train(c, data)
    assert_same_learner(a, b)
    assert not np.array_equal(a.weights()[0], c.weights()[0])


@pytest.mark.parametrize("cfg", [*CONFIGS, RECYCLING, MIRROR], ids=[*IDS, "recycling", "mirror"])
def test_resume_from_checkpoint_equals_uninterrupted_run(cfg: NQLConfig, tmp_path: Path) -> None:
    data = random_transitions(300)
    straight = NeuralQLearner(2, cfg, 9)
    train(straight, data[:120])
    halfway = straight.checkpoint()
    train(straight, data[120:])
    if cfg.recycle_period:
        assert straight.n_recycled > 0  # the resumed stretch recycles units too
    first = NeuralQLearner(2, cfg, 9)
    train(first, data[:120])
    first.save(tmp_path / "half.nql", metadata={"episode": 3, "reward": 812.0})
    resumed, meta = NeuralQLearner.load(tmp_path / "half.nql", expected_config=cfg)
    assert meta == {"episode": 3, "reward": 812.0}
    assert_same_learner(first, resumed)
    assert_same_tree(resumed.checkpoint(), halfway)
    if cfg.replay_size:
        assert resumed.replay.count == min(120, cfg.replay_size)
    train(resumed, data[120:])
    assert_same_learner(straight, resumed)
    # and the file a resumed run writes is the uninterrupted run's, byte for byte
    straight.save(tmp_path / "a.nql")
    resumed.save(tmp_path / "b.nql")
    assert (tmp_path / "a.nql").read_bytes() == (tmp_path / "b.nql").read_bytes()


def test_save_is_atomic_and_leaves_no_temporary(tmp_path: Path) -> None:
    learner = NeuralQLearner(2, PAPER, 0)
    path = tmp_path / "sub" / "x.nql"
    learner.save(path)
    learner.update([0.1, 0.0], 0.1, 1.0, [0.1, 0.0])
    learner.save(path)
    assert [p.name for p in path.parent.iterdir()] == ["x.nql"]


def test_missing_file_raises_weights_error(tmp_path: Path) -> None:
    with pytest.raises(WeightsError, match="not found") as info:
        NeuralQLearner.load(tmp_path / "absent.nql")
    assert "absent.nql" in str(info.value)


@pytest.mark.parametrize("damage", ["truncate", "flip", "garbage", "empty"])
def test_damaged_file_raises_weights_error(damage: str, tmp_path: Path) -> None:
    path = tmp_path / "w.nql"
    NeuralQLearner(2, SONQL, 0).save(path)
    raw = bytearray(path.read_bytes())
    if damage == "truncate":
        raw = raw[: len(raw) // 2]
    elif damage == "flip":
        raw[-100] ^= 0xFF
    elif damage == "garbage":
        raw = bytearray(b"not a checkpoint at all")
    else:
        raw = bytearray()
    path.write_bytes(bytes(raw))
    with pytest.raises(WeightsError) as info:
        NeuralQLearner.load(path)
    assert str(path) in str(info.value)


def test_mismatched_config_raises_weights_error(tmp_path: Path) -> None:
    path = tmp_path / "w.nql"
    NeuralQLearner(2, PAPER, 0).save(path)
    with pytest.raises(WeightsError, match="config differs"):
        NeuralQLearner.load(path, expected_config=dataclasses.replace(PAPER, hidden=(5, 3)))


def test_mismatched_architecture_raises_weights_error(tmp_path: Path) -> None:
    path = tmp_path / "w.nql"
    NeuralQLearner(2, PAPER, 0).save(path)
    payload = read_checkpoint(path)
    payload["config"]["hidden"] = [5, 3]  # weights are still 4-2
    write_checkpoint(path, payload)
    with pytest.raises(WeightsError, match="architecture"):
        NeuralQLearner.load(path)


@needs_torch
def test_benchmark_reports_microseconds() -> None:
    from learner_bench import benchmark  # training/learner_bench.py

    result = benchmark(PAPER, n=50)
    keys = {"greedy_us", "act_us", "update_us", "torch_greedy_us", "torch_update_us"}
    assert keys <= set(result)
    assert all(v > 0 for v in result.values())


def test_lr_decay_halves_the_step_after_its_horizon() -> None:
    config = NQLConfig.paper(lr_decay_updates=50)
    steps = []
    for n_updates in (0, 50, 150):
        learner = NeuralQLearner(2, config, seed=3)
        learner.n_updates = n_updates  # the same weights and sample, later in training
        before = learner.weights()
        learner.update([0.4, 0.05], 0.3, 1.0, [0.2, 0.05])
        steps.append(
            np.concatenate(
                [(a - b).ravel() for a, b in zip(learner.weights(), before, strict=True)]
            )
        )
    np.testing.assert_allclose(steps[1], steps[0] / 2, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(steps[2], steps[0] / 4, rtol=1e-9, atol=1e-15)
    with pytest.raises(ValueError, match="lr_decay_updates"):
        NQLConfig(lr_decay_updates=-1)


def _with_dormant_unit(cfg: NQLConfig, layer: int, unit: int) -> NeuralQLearner:
    """A learner with a full-enough database whose hidden unit ``unit`` of ``layer`` is
    saturated (a huge bias: its output is constant over every input)."""
    learner = NeuralQLearner(2, cfg, seed=4)
    for s, a, r, s2 in random_transitions(150):
        learner.replay.push(learner._scaled(s), a, r, learner._scaled(s2))
    learner.params[2 * layer][unit] = 0.0
    learner.params[2 * layer + 1][unit] = 30.0
    learner._form_online = None
    return learner


@pytest.mark.parametrize("mirror", [False, True])
@pytest.mark.parametrize("layer", [0, 1])
def test_recycling_renews_a_dormant_unit_and_keeps_the_function(layer: int, mirror: bool) -> None:
    cfg = NQLConfig.paper(replay_size=200, recycle_period=10, mirror_symmetric=mirror)
    learner = _with_dormant_unit(cfg, layer, unit=1)
    states = learner.replay.states[:150]
    q_before, before = learner.q_all(states), learner.weights()
    assert learner._recycle() == 1 and learner.n_recycled == 1
    after = learner.weights()
    # the function is kept (the constant unit's share moved into the next layer's bias) ...
    np.testing.assert_allclose(learner.q_all(states), q_before, atol=1e-5)
    # ... the unit has fresh incoming weights within the initial range and no outgoing ones
    r = init_ranges(cfg)[layer]
    assert np.all(np.abs(after[2 * layer][1]) <= r) and abs(after[2 * layer + 1][1]) <= r
    assert after[2 * layer + 1][1] != before[2 * layer + 1][1]
    assert np.all(after[2 * layer + 2][:, 1] == 0.0)
    # every other unit is untouched
    for i in (0, 2):
        if i < cfg.hidden[layer]:
            assert after[2 * layer][i].tobytes() == before[2 * layer][i].tobytes()
    # and the renewed unit learns again: its incoming weights get gradient within two steps
    for s, a, r_, s2 in random_transitions(2, seed=5):
        learner.update(s, a, r_, s2)
    assert not np.array_equal(learner.weights()[2 * layer][1], after[2 * layer][1])


def test_recycling_leaves_active_units_and_runs_on_its_period() -> None:
    cfg = NQLConfig.paper(replay_size=200, recycle_period=10)
    learner = NeuralQLearner(2, cfg, seed=4)
    train(learner, random_transitions(9))
    assert learner._recycle() == 0  # fresh units all vary over the inputs
    dormant = _with_dormant_unit(cfg, 1, unit=0)
    calls = []
    dormant._recycle = lambda: calls.append(dormant.n_updates) or 0  # type: ignore[method-assign]
    for s, a, r, s2 in random_transitions(25, seed=6):
        dormant.update(s, a, r, s2)
    assert calls == [10, 20]  # every recycle_period updates (one minibatch per update here)


def _one_step(cfg: NQLConfig) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """A learner of seed 6's weights before and after one update on the same transition."""
    learner = NeuralQLearner(2, cfg, seed=6)
    before = learner.weights()
    learner.update([0.4, 0.05], 0.3, 1.0, [0.2, 0.05])
    return before, learner.weights()


def test_recycling_config_is_checked() -> None:
    with pytest.raises(ValueError, match="replay"):
        NQLConfig.paper(recycle_period=100)
    with pytest.raises(ValueError, match="recycle_std"):
        NQLConfig.paper(replay_size=10, recycle_period=100, recycle_std=0.0)
    with pytest.raises(ValueError, match="recycle_period"):
        NQLConfig.paper(replay_size=10, recycle_period=-1)


def test_td_error_bootstraps_on_the_greedy_value_of_the_next_state() -> None:
    """TD = r + gamma * max_a' Q(s', a') - Q(s, a) (Q-learning, Fig. 4 (e))."""
    learner = NeuralQLearner(2, PAPER, seed=5)
    s, a, r, s2 = [0.4, 0.05], 0.3, 1.0, [-0.7, 0.1]
    q_next = learner.q_values(s2)
    expected_td = r + 0.9 * q_next.max() - learner.q(s, a)
    assert learner.update(s, a, r, s2) == pytest.approx(expected_td, rel=1e-12)
    assert q_next.max() - q_next.mean() > 1e-6  # the max is not some other summary of Q(s')


def test_checkpoint_file_is_readable_by_others(tmp_path: Path) -> None:
    """Atomic writes go through a private temporary file; the checkpoint itself is 0644."""
    import stat

    path = tmp_path / "w.ckpt"
    NeuralQLearner(2, NQLConfig.paper(), seed=0).save(path)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
    assert not list(tmp_path.glob(".*.tmp"))


# -- the checkpoint format (odin_mj/learning/checkpoint.py's docstring is the spec) -----------
def test_checkpoint_file_follows_the_documented_format(tmp_path: Path) -> None:
    learner = NeuralQLearner(2, SONQL, 0)
    train(learner, random_transitions(40))
    path = tmp_path / "w.ckpt"
    learner.save(path, metadata={"episode": 1})
    raw = path.read_bytes()
    assert raw.startswith(b"ODIN-NQL-CHECKPOINT v2\n") and raw.startswith(MAGIC)
    digest, body = raw[23:87], raw[88:]
    assert raw[87:88] == b"\n" and hashlib.sha256(body).hexdigest().encode() == digest
    with zipfile.ZipFile(io.BytesIO(body)) as archive:
        names = archive.namelist()
        assert all(i.compress_type == zipfile.ZIP_STORED for i in archive.infolist())
    assert names[0] == "header.json" and all(n.endswith(".npy") for n in names[1:])
    with np.load(io.BytesIO(body), allow_pickle=False) as npz:  # no pickle anywhere
        header = json.loads(npz["header.json"])
        assert header["format"] == "odin-nql-checkpoint" and header["format_version"] == 2
        tree = header["payload"]
        assert tree["metadata"] == {"episode": 1} and tree["n_updates"] == 4 * 40  # 4 per step
        assert tree["network"][0] == {"__ndarray__": "network/0"}
        np.testing.assert_array_equal(npz["network/0"], learner.weights()[0])
        np.testing.assert_array_equal(npz["replay/states"], learner.replay.states)


def test_checkpoint_payload_types_round_trip(tmp_path: Path) -> None:
    payload = {
        "int": 2**100,
        "float": 0.1 + 0.2,
        "nan": float("nan"),
        "bool": True,
        "none": None,
        "text": "x",
        "tuple": (1, 2.5),
        "np_scalars": [np.float32(0.5), np.int64(3), np.bool_(False)],
        "arrays": {"f32": np.arange(3, dtype=np.float32), "i": np.eye(2, dtype=np.int64)},
        "scalar_array": np.array(1.5),
    }
    write_checkpoint(tmp_path / "p", payload)
    back = read_checkpoint(tmp_path / "p")
    assert back["int"] == 2**100 and back["float"] == 0.1 + 0.2 and np.isnan(back["nan"])
    assert (back["bool"], back["none"], back["text"], back["tuple"]) == (True, None, "x", [1, 2.5])
    assert back["np_scalars"] == [0.5, 3, False]
    assert_same_tree(back["arrays"], payload["arrays"])
    assert back["scalar_array"].shape == () and back["scalar_array"] == 1.5
    for bad in ({1: "non-string key"}, {"o": np.array([None])}, {"s": {1, 2}}):
        with pytest.raises(TypeError):
            write_checkpoint(tmp_path / "bad", bad)
    assert not (tmp_path / "bad").exists()


def test_same_payload_gives_the_same_bytes(tmp_path: Path) -> None:
    learner = NeuralQLearner(2, EVERYTHING, 0)
    train(learner, random_transitions(30))
    learner.save(tmp_path / "a")
    learner.save(tmp_path / "b")
    assert (tmp_path / "a").read_bytes() == (tmp_path / "b").read_bytes()


@pytest.mark.parametrize("kind", ["npz", "zip-body", "bad-header-json", "short-magic"])
def test_wrong_format_file_raises_weights_error(kind: str, tmp_path: Path) -> None:
    path = tmp_path / "w.ckpt"
    if kind == "npz":  # a plain npz is not a checkpoint
        with path.open("wb") as f:
            np.savez(f, a=np.zeros(3))
        match = "not an odin-mj NQL checkpoint"
    elif kind == "short-magic":
        path.write_bytes(MAGIC[:10])
        match = "truncated"
    else:  # a correct checksum over a body that is not what the header line promises
        if kind == "zip-body":
            body = b"PK not really a zip"
        else:
            buf = io.BytesIO()
            with zipfile.ZipFile(buf, "w") as z:
                z.writestr("header.json", json.dumps({"format": "other", "payload": {}}))
            body = buf.getvalue()
        path.write_bytes(MAGIC + hashlib.sha256(body).hexdigest().encode() + b"\n" + body)
        match = "unreadable"
    with pytest.raises(WeightsError, match=match) as info:
        NeuralQLearner.load(path)
    assert str(path) in str(info.value)


def _version_1_file(learner: NeuralQLearner, path: Path) -> None:
    """What the torch-based writer wrote before version 2: magic v1, SHA-256, torch.save of the
    payload with tensors, the network as a torch.nn.Sequential state_dict, the old key
    "activation" (a field since removed, at its default) in the config."""
    from collections import OrderedDict

    def tensors(obj: Any) -> Any:
        if isinstance(obj, dict):
            return {k: tensors(v) for k, v in obj.items()}
        return torch.from_numpy(obj.copy()) if isinstance(obj, np.ndarray) else obj

    data = learner.checkpoint()
    params = data.pop("network")
    data = tensors(data)
    data["network"] = OrderedDict(
        (f"{2 * (i // 2)}.{'weight' if i % 2 == 0 else 'bias'}", torch.from_numpy(p))
        for i, p in enumerate(params)
    )
    data["config"] = {**data["config"], "activation": "logistic"}
    data["format_version"] = 1
    buffer = io.BytesIO()
    torch.save({**data, "metadata": {"episode": 2}}, buffer)
    body = buffer.getvalue()
    digest = hashlib.sha256(body).hexdigest().encode()
    path.write_bytes(b"ODIN-NQL-CHECKPOINT v1\n" + digest + b"\n" + body)


@needs_torch
@pytest.mark.parametrize("cfg", CONFIGS, ids=IDS)
def test_version_1_files_still_load_and_convert_bitwise(cfg: NQLConfig, tmp_path: Path) -> None:
    from convert_checkpoint import convert  # training/convert_checkpoint.py

    learner = NeuralQLearner(2, cfg, 4)
    train(learner, random_transitions(80))
    old = tmp_path / "old.ckpt"
    _version_1_file(learner, old)
    loaded, meta = NeuralQLearner.load(old, expected_config=cfg)
    assert meta == {"episode": 2}
    assert_same_learner(learner, loaded)
    new = tmp_path / "new.ckpt"
    assert "bitwise equal" in convert(old, new)
    assert new.read_bytes().startswith(MAGIC)
    converted, meta = NeuralQLearner.load(new, expected_config=cfg)
    assert meta == {"episode": 2}
    assert_same_learner(learner, converted)
    assert convert(new, new) == "already current"
    assert upgrade_payload(read_checkpoint(new))["network"][0].shape == (4, 3)


def _without_torch(code: str) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter in which ``import torch`` fails."""
    block = (
        "import sys\n"
        "class _NoTorch:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] == 'torch':\n"
        "            raise ImportError('torch blocked by the test')\n"
        "sys.meta_path.insert(0, _NoTorch())\n"
    )
    return subprocess.run(
        [sys.executable, "-c", block + code], capture_output=True, text=True, cwd=REPO
    )


def test_learner_needs_no_torch() -> None:
    code = (
        "import odin_mj.learning.learner as L\n"
        "from odin_mj.learning.config import NQLConfig\n"
        "l = L.NeuralQLearner(2, NQLConfig.sonql(), 0)\n"
        "l.update([0.1, 0.0], 0.2, 1.0, [0.0, 0.0])\n"
        "print(l.greedy([0.1, 0.0]))\n"
    )
    result = _without_torch(code)
    assert result.returncode == 0, result.stderr


@pytest.mark.parametrize("name", ["target_following.ckpt", "obstacle_avoidance.ckpt"])
def test_shipped_weights_are_version_2_and_load_without_torch(name: str) -> None:
    assert (WEIGHTS / name).read_bytes().startswith(MAGIC)
    code = (
        "from pathlib import Path\n"
        "from odin_mj.learning.checkpoint import read_checkpoint\n"
        "from odin_mj.learning.learner import NeuralQLearner\n"
        f"data = read_checkpoint(Path('odin_mj/weights/{name}'))\n"
        "for dof, state in data['learners'].items():\n"
        "    learner = NeuralQLearner.from_checkpoint(state, source=dof)\n"
        "    assert 'replay' not in state and learner.config.hidden == (32, 32)\n"
        "    print(dof, learner.greedy([0.5] * learner.n_state))\n"
    )
    result = _without_torch(code)
    assert result.returncode == 0, result.stderr
    assert len(result.stdout.split()) == 6
