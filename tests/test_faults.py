"""One fault value for every front door (odin_mj.tasks.faults): its checks, how it acts, how a
mission's configuration records it, and that the suite, Gymnasium, training's environments,
the mission, the benchmark and the soak all take it."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import odin_mj  # noqa: F401  (registers the Gymnasium ids)
from odin_mj import suite
from odin_mj.apps.benchmark import run_benchmark
from odin_mj.apps.mission import run_mission
from odin_mj.apps.soak import run_soak
from odin_mj.perception.pipeline import PerceptionConfig
from odin_mj.sim.current import CurrentConfig
from odin_mj.tasks.episode import make_environment
from odin_mj.tasks.faults import Faults
from odin_mj.tasks.mission import MissionConfig

#: Every kind of fault at once (one thruster: what a mission records).
ALL = Faults(
    failed_thrusters=(2,),
    sonar_dropout=0.3,
    camera_blackout=(0.5, 2.0),
    current=CurrentConfig(mean_world=(0.05, 0.0, 0.0)),
)


class _Recorder:
    """Stands in for a Vehicle: records the thruster switches."""

    def __init__(self) -> None:
        self.calls: list[tuple[int, bool]] = []

    def fail_thruster(self, index: int, failed: bool = True) -> None:
        self.calls.append((index, failed))


def test_faults_are_checked_and_normalised() -> None:
    assert Faults(failed_thrusters=[5, 1, 5]).failed_thrusters == (1, 5)
    for bad in (
        {"failed_thrusters": (8,)},
        {"failed_thrusters": (-1,)},
        {"sonar_dropout": 1.5},
        {"sonar_dropout": float("nan")},
        {"camera_blackout": (1.0, -2.0)},
        {"camera_blackout": (1.0,)},
        {"camera_blackout": (float("inf"), 2.0)},
    ):
        with pytest.raises(ValueError):
            Faults(**bad)
    with pytest.raises(TypeError, match="CurrentConfig"):
        Faults(current=(0.1, 0.0, 0.0))


def test_the_blackout_window_and_the_thruster_switches() -> None:
    blind = Faults(camera_blackout=(10.0, 5.0))
    assert [blind.camera_blind(t) for t in (9.9, 10.0, 14.9, 15.0)] == [False, True, True, False]
    assert not Faults().camera_blind(0.0)
    vehicle = _Recorder()
    Faults(failed_thrusters=(1, 6)).fail_thrusters(vehicle)
    Faults(failed_thrusters=(6, 7)).fail_thrusters(vehicle, before=Faults(failed_thrusters=(1, 6)))
    assert vehicle.calls == [(1, True), (6, True), (1, False), (7, True)]


def test_pings_are_lost_with_one_draw_per_beam() -> None:
    ranges = np.arange(1.0, 9.0)
    draws = np.random.default_rng(4).random(8)
    lost = Faults(sonar_dropout=0.5).drop_pings(ranges, np.random.default_rng(4))
    np.testing.assert_array_equal(lost, np.where(draws < 0.5, np.inf, ranges))
    rng = np.random.default_rng(4)
    np.testing.assert_array_equal(Faults().drop_pings(ranges, rng), ranges)
    assert rng.random() == np.random.default_rng(4).random(9)[8]  # drawn even at 0


def test_a_mission_configuration_records_the_faults() -> None:
    config = MissionConfig().with_faults(ALL)
    assert config.faults == ALL
    assert (config.failed_thruster, config.target_lost) == (2, (0.5, 2.0))
    assert config.perception.sonar_dropout == 0.3 and config.current == ALL.current
    plain = MissionConfig()
    assert plain.with_faults(None) is plain and plain.with_faults(Faults()) is plain
    realistic = MissionConfig(perception=PerceptionConfig.realistic())
    kept = realistic.with_faults(Faults(failed_thrusters=(0,)))
    assert kept.perception == realistic.perception  # a dropout of 0 leaves the sensors' own
    assert realistic.with_faults(Faults(sonar_dropout=0.2)).perception.sonar_dropout == 0.2
    with pytest.raises(ValueError, match="at most one thruster"):
        plain.with_faults(Faults(failed_thrusters=(0, 1)))


def _rollout(env, steps: int = 3) -> list[dict]:  # noqa: ANN001
    ts = env.reset()
    rows = [ts.observation]
    for _ in range(steps):
        ts = env.step(np.array([0.3, 0.0, 0.0]))
        rows.append(ts.observation)
    return rows


def test_the_suite_and_training_environments_take_the_faults() -> None:
    """``faults=`` and the same faults in the configuration give the same run, and each fault
    acts: the failed thruster delivers nothing, the camera is blind in its window, the water
    moves."""
    with_faults = suite.load("odin", "follow", task_kwargs={"random": 2}, faults=ALL)
    in_config = suite.load(
        "odin", "follow", task_kwargs={"random": 2, "config": MissionConfig().with_faults(ALL)}
    )
    a, b = _rollout(with_faults), _rollout(in_config)
    for oa, ob in zip(a, b, strict=True):
        for k in oa:
            np.testing.assert_array_equal(oa[k], ob[k])
    # Blind over [0.5, 2.5) s: the percepts at t = 1 and 2 s (not at 0 and 3 s).
    assert [float(o["target_visible"][0]) for o in a] == [1.0, 0.0, 0.0, 1.0]
    physics = with_faults.physics
    assert physics.thruster_forces()[2] == 0.0 and np.abs(physics.thruster_forces()).max() > 0
    assert physics.current_world()[0] == pytest.approx(0.05)
    for env in (with_faults, in_config):
        env.close()
    training = make_environment(MissionConfig(), "avoid", seed=1, random=1, faults=ALL)
    assert training.task.faults == ALL
    training.close()


def test_gymnasium_takes_the_faults() -> None:
    env = gymnasium.make("odin_mj/FollowX-v0", faults=Faults(failed_thrusters=(5,)))
    assert env.unwrapped.task.faults == Faults(failed_thrusters=(5,))
    env.reset(seed=0)
    env.step(np.array([1.0], np.float32))
    assert env.unwrapped.dm_env.physics.thruster_forces()[5] == 0.0
    env.close()


def test_the_mission_and_the_benchmark_take_the_faults(tmp_path) -> None:
    faults = Faults(failed_thrusters=(3,), camera_blackout=(2.0, 3.0))
    given = run_mission(6.0, out=None, video=False, progress=False, faults=faults)
    configured = run_mission(
        6.0, out=None, video=False, progress=False, config=MissionConfig().with_faults(faults)
    )
    for m in (given, configured):
        m.pop("wall_time_s")
    assert given == configured and given["config"]["failed_thruster"] == 3
    result = run_benchmark(
        ["default"], ["hybrid"], seconds=4.0, workers=1, out=tmp_path, progress=False,
        faults=faults,
    )  # fmt: skip
    settings = result["settings"]
    assert settings["target_lost"] == [2.0, 3.0]
    assert settings["mission_config"]["failed_thruster"] == 3
    assert settings["mission_config"]["target_lost"] is None  # the blackout goes apart
    with pytest.raises(ValueError, match="two camera blackouts"):
        run_benchmark(
            ["default"], ["hybrid"], seconds=4.0, out=tmp_path, target_lost=(1.0, 2.0),
            faults=faults,
        )  # fmt: skip


def test_the_soak_starts_from_the_faults() -> None:
    report = run_soak(0.01, seed=1, progress=False, faults=Faults(failed_thrusters=(4,)))
    assert report["thrusters_failed_at_end"] == [4] and report["ok"]
    with pytest.raises(TypeError, match="Faults"):
        run_soak(0.01, faults={"failed_thrusters": (4,)})
