"""The faults of a run, one value every front door takes: ``Faults``.

    from odin_mj.tasks.faults import Faults
    faults = Faults(failed_thrusters=(2,), sonar_dropout=0.1, camera_blackout=(30.0, 20.0))
    suite.load("odin", "follow", faults=faults)
    gymnasium.make("odin_mj/Follow-v0", faults=faults)
    make_environment(config, "follow", faults=faults)        # odin-mj train's environments
    run_mission(60.0, faults=faults); run_benchmark(..., faults=faults)
    run_soak(0.5, faults=faults)                              # the faults it starts with

Four faults, each off by default:

- a thruster failure: the thruster delivers nothing and the allocator knows it (fault detected,
  ``Vehicle.fail_thruster``);
- sonar dropout: each beam's ping lost (read as no return) with this probability;
- a camera blackout: the camera loses the target for (start s, duration s) of simulated time;
- a water current (``odin_mj.sim.current.CurrentConfig``): constant, or a seeded random process
  stepped every control period.

A mission or training task keeps its faults in its ``MissionConfig`` (``failed_thruster``,
``perception.sonar_dropout``, ``target_lost``, ``current``: what a run writes beside its
results): ``MissionConfig.with_faults`` adds a ``Faults`` to a configuration and
``MissionConfig.faults`` reads them back; the tasks act on them through the methods here. The
soak (``odin-mj soak``) switches its faults at random while it runs, from one ``Faults`` value
to the next, through the same methods. Where the pings are lost differs, so that no result
changes: a task's perception loses them with its own seeded sonar noise
(``PerceptionConfig.sonar_dropout``), the soak on its raw scans with its own generator
(``drop_pings``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from odin_mj.sim.current import CurrentConfig
from odin_mj.sim.names import N_THRUSTERS
from odin_mj.sim.vehicle import Vehicle

__all__ = ["Faults"]


@dataclass(frozen=True)
class Faults:
    """Which faults act (module docstring). Thruster indices count from 0; a tuple, so that a
    run (the soak) may fail several at once."""

    failed_thrusters: tuple[int, ...] = ()  #: thrusters that deliver nothing (0-based)
    sonar_dropout: float = 0.0  #: probability that a beam's ping is lost, in [0, 1]
    #: (start s, duration s): the camera loses the target then (simulated time), or None.
    camera_blackout: tuple[float, float] | None = None
    current: CurrentConfig | None = None  #: the water's current, or None: still water

    def __post_init__(self) -> None:
        failed = tuple(self.failed_thrusters)
        if not all(isinstance(k, int | np.integer) and 0 <= k < N_THRUSTERS for k in failed):
            raise ValueError(
                f"failed_thrusters must be indices in 0..{N_THRUSTERS - 1}, got {failed!r}"
            )
        object.__setattr__(self, "failed_thrusters", tuple(sorted({int(k) for k in failed})))
        if not 0.0 <= self.sonar_dropout <= 1.0:  # NaN fails this too
            raise ValueError(f"sonar_dropout must be in [0, 1], got {self.sonar_dropout}")
        if self.camera_blackout is not None:
            window = tuple(self.camera_blackout)
            if len(window) != 2 or not all(math.isfinite(v) for v in window) or window[1] < 0:
                raise ValueError(
                    "camera_blackout must be (start s, duration s >= 0), finite, got "
                    f"{self.camera_blackout!r}"
                )
            object.__setattr__(self, "camera_blackout", window)
        if self.current is not None and not isinstance(self.current, CurrentConfig):
            raise TypeError(f"current must be a CurrentConfig or None, got {self.current!r}")

    def camera_blind(self, t: float) -> bool:
        """Whether the camera is blacked out at simulated time ``t`` (s)."""
        window = self.camera_blackout
        return window is not None and window[0] <= t < window[0] + window[1]

    def fail_thrusters(self, vehicle: Vehicle, before: Faults | None = None) -> None:
        """Set ``vehicle``'s thrusters from the failures of ``before`` (None: none) to these:
        a thruster failed only here fails, one failed only in ``before`` is restored."""
        was = set(() if before is None else before.failed_thrusters)
        for k in sorted(was - set(self.failed_thrusters)):
            vehicle.fail_thruster(k, False)
        for k in self.failed_thrusters:
            if k not in was:
                vehicle.fail_thruster(k, True)

    def drop_pings(self, ranges: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``ranges`` (m, one per beam) with each ping lost (np.inf) with probability
        ``sonar_dropout``: one draw of ``rng`` per beam, whatever the probability, so that a
        seeded generator gives the same sequence for the same number of scans."""
        return np.where(rng.random(np.shape(ranges)) < self.sonar_dropout, np.inf, ranges)
