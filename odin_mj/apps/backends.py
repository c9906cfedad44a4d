"""Where training trials run: a local process pool (the default) or Ray tasks.

A backend takes a list of trial jobs (``TrialJob``: the trial spec, ``TrainConfig``, the
trial's index, the run's folder and the function that runs one trial), runs them with at most
``workers`` at a time, reports finished episodes through a callback and yields each trial's
result as it finishes. The training's function (``odin_mj.apps.train.run_trial``) is seeded from
(spec, trial) alone and resumes from the trial's checkpoint, so the backends give the same
episode rewards and the same resumability; they differ only in where the processes live. The
job carries its function (a module-level one, which a spawn worker or a Ray task imports by
name), so the backends import nothing of the training:

- ``LocalPoolBackend``: a ``spawn`` multiprocessing pool on this machine (``--backend local``).
- ``RayBackend``: one Ray task per trial (``--backend ray``, the optional extra
  ``pip install 'odin-mj[ray]'``). Without an address it starts a private local Ray with
  ``workers`` CPUs and stops it at the end; with ``address`` (or ``RAY_ADDRESS``) it joins an
  existing cluster, whose nodes need odin-mj installed and the run's folder on a shared file
  system (the trials write their checkpoints there).

A backend is a context manager: ``RayBackend`` starts Ray at its first ``run`` and stops it (if
it started it) on exit, so several runs (a sweep's cells) share one Ray start.
"""

from __future__ import annotations

import abc
import contextlib
import dataclasses
import logging
import multiprocessing as mp
import os
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from odin_mj.apps.trial import TrainConfig

#: --backend choices.
BACKENDS = ("local", "ray")
#: What the missing extra's error says.
RAY_INSTALL_HINT = "pip install 'odin-mj[ray]'"


class BackendUnavailable(ValueError):
    """The backend's package is not installed (a ValueError: the CLI's one-line error)."""


@dataclass(frozen=True)
class TrialJob:
    """One trial of a training run: ``work(cfg, trial, Path(out), queue)``, where ``queue``
    takes the trial's finished episodes (``queue.put(n)``) and the result is a dict."""

    cfg: TrainConfig
    trial: int
    out: str
    work: Callable[..., dict]
    """Runs the trial (``odin_mj.apps.train.run_trial``): a module-level function, which
    travels to a spawn worker or a Ray task by name."""


#: Called with a number of episodes just finished (or found finished on disk).
Progress = Callable[[int], None]


class TrialBackend(abc.ABC):
    """Runs trial jobs; see the module's docstring."""

    name: str = ""

    @abc.abstractmethod
    def run(
        self, jobs: Sequence[TrialJob], workers: int, progress: Progress
    ) -> Iterator[tuple[int, dict]]:
        """Run `jobs`, at most `workers` at a time; yield (trial, run_trial's result) as each
        finishes. Closing the iterator early (an exception in the caller, Ctrl-C, SIGTERM as
        SystemExit) stops the jobs still running."""

    def close(self) -> None:  # noqa: B027 (a hook: the local pool holds nothing to release)
        """Release what the backend started (nothing for the local pool)."""

    def __enter__(self) -> TrialBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _worker(args: tuple[TrialJob, Any]) -> tuple[int, dict]:
    job, queue = args
    return job.trial, job.work(job.cfg, job.trial, Path(job.out), queue)


class LocalPoolBackend(TrialBackend):
    """The trials in a ``spawn`` pool of `workers` processes on this machine; progress comes
    back through a manager queue."""

    name = "local"

    def run(
        self, jobs: Sequence[TrialJob], workers: int, progress: Progress
    ) -> Iterator[tuple[int, dict]]:
        ctx = mp.get_context("spawn")
        with ctx.Manager() as manager:
            queue = manager.Queue()

            def drain() -> None:
                while not queue.empty():
                    progress(queue.get())

            args = [(job, queue) for job in jobs]
            with ctx.Pool(max(1, workers)) as pool:
                pending = pool.imap_unordered(_worker, args)
                for _ in range(len(args)):
                    while True:
                        try:
                            item = pending.next(timeout=0.5)
                            break
                        except mp.TimeoutError:
                            drain()
                    drain()
                    yield item
                drain()


class _Counter:
    """A Ray actor that adds up the episodes the trials report; the driver takes the sum."""

    def __init__(self) -> None:
        self.episodes = 0

    def add(self, n: int) -> None:
        self.episodes += n

    def take(self) -> int:
        n, self.episodes = self.episodes, 0
        return n


class _RayProgress:
    """A trial's episode queue (``put(n)``) inside a Ray task: adds to the counter actor. It
    waits for the call, so that every episode is counted before the trial's result reaches the
    driver."""

    def __init__(self, counter: Any) -> None:
        self.counter = counter

    def put(self, n: int) -> None:
        import ray

        ray.get(self.counter.add.remote(n))


def _ray_trial(job: TrialJob, progress: _RayProgress) -> tuple[int, dict]:
    return job.trial, job.work(job.cfg, job.trial, Path(job.out), progress)


def _import_ray():  # noqa: ANN202
    try:
        import ray
    except ImportError as exc:
        raise BackendUnavailable(
            f"--backend ray needs Ray, which is not installed ({exc}); {RAY_INSTALL_HINT}"
        ) from None
    return ray


@contextlib.contextmanager
def _sigterm_through_ray() -> Iterator[None]:
    """Ray's blocking calls turn an exception that a signal handler raises in them into
    SystemExit(1) (Ray 2.61: SIGTERM during ``ray.wait``), which would lose the training's
    exit status 143. The signal is recorded on its way to the handler in force, and that
    handler is called again to raise its own exception in place of Ray's."""
    previous = signal.getsignal(signal.SIGTERM)
    if threading.current_thread() is not threading.main_thread() or not callable(previous):
        yield
        return
    caught: list[int] = []

    def handler(signum: int, frame: Any) -> None:
        caught.append(signum)
        previous(signum, frame)

    signal.signal(signal.SIGTERM, handler)
    try:
        yield
    except SystemExit:
        if caught:
            previous(caught[0], None)
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)


class RayBackend(TrialBackend):
    """Each trial a Ray task of one CPU, at most `workers` in flight (also on a cluster, so
    ``--workers`` means the same on both backends)."""

    name = "ray"

    def __init__(self, address: str | None = None) -> None:
        self._ray = _import_ray()  # at the door: a missing extra fails before any work
        self.address = address
        self._started = False

    def _ensure_started(self, workers: int) -> None:
        ray = self._ray
        if ray.is_initialized():  # the caller's own Ray, or a previous run of this backend
            return
        address = self.address or os.environ.get("RAY_ADDRESS") or None
        options: dict[str, Any] = {
            "include_dashboard": False,
            "logging_level": logging.WARNING,  # no "Started a local Ray instance" banners
        }
        if address in (None, "local"):
            options["num_cpus"] = max(1, workers)
        # ray.init installs its own SIGTERM handler (sys.exit(15)); keep ours, the training's
        # (exit status 143 and the pool's clean-up, as on the local backend).
        main = threading.current_thread() is threading.main_thread()
        previous = signal.getsignal(signal.SIGTERM) if main else None
        ray.init(address=address, **options)
        if main and previous is not None:
            signal.signal(signal.SIGTERM, previous)
        self._started = True

    def run(
        self, jobs: Sequence[TrialJob], workers: int, progress: Progress
    ) -> Iterator[tuple[int, dict]]:
        ray = self._ray
        self._ensure_started(workers)
        task = ray.remote(num_cpus=1)(_ray_trial)
        counter = ray.remote(num_cpus=0)(_Counter).remote()

        def drain() -> None:
            n = ray.get(counter.take.remote())
            if n:
                progress(n)

        # Absolute: a worker's working folder need not be ours (a cluster's nodes).
        waiting = [dataclasses.replace(job, out=str(Path(job.out).resolve())) for job in jobs]
        running: dict[Any, TrialJob] = {}
        try:
            with _sigterm_through_ray():
                while waiting or running:
                    while waiting and len(running) < max(1, workers):
                        job = waiting.pop(0)
                        ref = task.remote(job, _RayProgress(counter))
                        running[ref] = job
                    ready, _ = ray.wait(list(running), num_returns=1, timeout=0.5)
                    drain()
                    for ref in ready:
                        del running[ref]
                        yield ray.get(ref)
                drain()
        finally:
            # Ctrl-C, SIGTERM, an error or a caller that stopped early: nothing keeps running.
            for ref in running:
                with contextlib.suppress(Exception):
                    ray.cancel(ref, force=True)
            with contextlib.suppress(Exception):
                ray.kill(counter)

    def close(self) -> None:
        if self._started:
            self._started = False
            self._ray.shutdown()


def make_backend(name: str, address: str | None = None) -> TrialBackend:
    """The backend called `name` (one of BACKENDS); ``BackendUnavailable`` if its package is
    missing, ValueError for an unknown name or an address given to the local backend."""
    if name == "local":
        if address:
            raise ValueError("--address names a Ray cluster: use it with --backend ray")
        return LocalPoolBackend()
    if name == "ray":
        return RayBackend(address)
    raise ValueError(f"backend must be one of {BACKENDS}, got {name!r}")
