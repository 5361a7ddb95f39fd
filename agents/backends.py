"""Where many independent episodes (or rollouts) run: this process, spawned processes, or Ray.

One call, :func:`map_episodes` (or :class:`Executor` to keep workers between calls), runs a picklable
``fn`` on each task and returns the results **in task order**.  Each task carries everything its episode
depends on (its env as an :class:`EnvSpec`, its seed), so the results are the same, bit for bit, on every
backend and for any number of workers::

    records = map_episodes(fly, tasks, backend="ray", jobs=2)     # == map_episodes(fly, tasks)

``serial``
    In this process, one task after the other.
``process``
    ``jobs`` processes of the ``spawn`` context (PyBullet clients belong to one process); ``jobs`` defaults
    to the CPU count.
``ray``
    Ray tasks (one CPU each).  Without ``address`` a local Ray is started in this process
    (``ray.init(num_cpus=jobs)``) and shut down after; with ``address`` (``auto``, ``HOST:PORT`` or
    ``ray://HOST:10001``) it connects to that cluster (``jobs`` then caps the tasks in flight).  A Ray
    already initialised by the caller is used as it is and left running.  Ray is imported only here, only
    for this backend (``pip install "aca-gym[ray]"``); the cluster's workers need aca-gym installed too.

Ctrl-C: the serial backend raises :class:`MapInterrupted` with the tasks before the one it stopped (the
episode loops defer it to a step boundary, :mod:`aca_gym.agents.interrupts`); the process and ray backends
stop their workers (workers ignore SIGINT; process workers are killed, a local Ray is shut down, on a
cluster the few tasks in flight finish and are dropped) and raise :class:`MapInterrupted` holding the tasks
that finished.  The process backend shares no lock or queue between processes, so stopping it cannot hang
(see :class:`_Workers`).

Workers build envs from an :class:`EnvSpec` and keep the last few (:func:`cached`), so a worker that flies
many episodes of one env builds it once; an episode resets its env with its own seed, so it does not
depend on which episodes the worker flew before.
"""

from __future__ import annotations

import argparse
import json
import os
import re
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, TypeVar

from aca_gym.arg_types import int_at_least

__all__ = [
    "BACKENDS",
    "RAY_INSTALL_HINT",
    "EnvSpec",
    "Executor",
    "MapInterrupted",
    "map_episodes",
    "check_backend",
    "cached",
    "close_cached",
    "add_backend_arguments",
    "backend_from_args",
]

#: The backends, in order of reach.
BACKENDS = ("serial", "process", "ray")
RAY_INSTALL_HINT = 'backend "ray" needs Ray: pip install "aca-gym[ray]"'
#: Envs a worker keeps built (least recently used closed first).
CACHE_SIZE = 8
_ADDRESS = re.compile(r"^(auto|ray://[A-Za-z0-9_.\-]+:\d{1,5}|[A-Za-z0-9_.\-]+:\d{1,5})$")

T = TypeVar("T")
R = TypeVar("R")


class MapInterrupted(KeyboardInterrupt):
    """Ctrl-C during a process/ray map: ``results[k]`` is the result of task ``indices[k]`` (task order)."""

    def __init__(self, results: list[Any], indices: list[int]):
        super().__init__(f"interrupted after {len(results)} finished tasks")
        self.results = results
        self.indices = indices


# ---------------------------------------------------------------------------------------------- checks
def check_backend(backend: Any, address: Any = None, jobs: Any = None) -> tuple[str, str | None, int | None]:
    """Validate a backend choice; returns ``(backend, address, jobs)``.

    Raises
    ------
    ValueError
        Unknown backend, an address for a backend other than ``ray``, a malformed address, or ``jobs`` not
        an integer >= 1 (None: the CPU count, or the cluster's CPUs).
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if address is not None:
        if backend != "ray":
            raise ValueError(f"address = {address!r} applies to backend 'ray' only (backend is {backend!r})")
        if not isinstance(address, str) or not _ADDRESS.match(address):
            raise ValueError(f"address must be 'auto', 'HOST:PORT' or 'ray://HOST:PORT', got {address!r}")
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ValueError(f"jobs must be an integer >= 1 or None, got {jobs!r}")
    return backend, address, jobs


# ---------------------------------------------------------------------------------------------- workers
def _check_reachable(address: str, timeout: float = 5.0) -> None:
    """A TCP connect to ``HOST:PORT`` (``ray://`` or not) before ``ray.init``, which retries for minutes."""
    if address == "auto":
        return
    import socket

    host, port = address.removeprefix("ray://").rsplit(":", 1)
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as exc:
        raise ValueError(f"could not start the Ray cluster at {address}: nothing answers there ({exc})") from None


def _ignore_sigint() -> None:
    """In a worker: Ctrl-C reaches the whole process group; only the driver acts on it (a SIGINT blocked
    while the worker started is dropped)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def _worker_main(conn: Any) -> None:
    """A process-backend worker: ``(fn, index, task)`` in, ``(index, ok, result or exception)`` out, until
    ``None`` or the driver's end of the pipe closes.  SIGINT is ignored (blocked from the start, see
    :class:`_Workers`): Ctrl-C reaches the whole process group and only the driver acts on it."""
    _ignore_sigint()
    while True:
        try:
            item = conn.recv()
        except (EOFError, OSError):
            return
        if item is None:
            return
        fn, index, task = item
        try:
            reply = (index, True, fn(task))
        except Exception as exc:  # noqa: BLE001 (re-raised in the driver)
            reply = (index, False, exc)
        try:
            conn.send(reply)
        except (EOFError, OSError):
            return
        except Exception as exc:  # noqa: BLE001 (an unpicklable result or exception)
            conn.send((index, False, RuntimeError(f"task {index}: its result cannot be sent back ({exc})")))


class _Workers:
    """``n`` spawned worker processes, each with its own pipe and at most one task at a time.

    No lock or queue is shared between processes (unlike ``multiprocessing.Pool``, whose ``terminate``
    waits for a lock an idle worker holds while it blocks on the empty task queue, and whose ``imap`` waits
    forever for a worker that died): stopping them is a SIGKILL and a join, which always returns.  The workers
    are started with SIGINT blocked (inherited across exec), so a Ctrl-C while they import cannot kill one
    half-started.
    """

    def __init__(self, n: int):
        import multiprocessing
        import signal

        ctx = multiprocessing.get_context("spawn")
        self.procs: list[Any] = []
        self.conns: list[Any] = []
        # SIGINT is blocked while they start: the block is inherited across fork and exec, so a Ctrl-C while a
        # worker imports cannot kill it half-started (it then ignores SIGINT).  Here a Ctrl-C of that moment
        # is held by the deferred handler (another thread, BLAS's, may take the signal) and raised after.  The
        # resource tracker is started first: starting it unblocks SIGINT (resource_tracker.ensure_running).
        from multiprocessing import resource_tracker

        from aca_gym.agents.interrupts import DeferredInterrupt

        resource_tracker.ensure_running()
        try:
            with DeferredInterrupt() as interrupt:
                blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
                try:
                    for _ in range(n):
                        mine, theirs = ctx.Pipe(duplex=True)
                        proc = ctx.Process(target=_worker_main, args=(theirs,), daemon=True, name="aca-gym-worker")
                        self.procs.append(proc)
                        self.conns.append(mine)
                        proc.start()
                        theirs.close()
                finally:
                    signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
                interrupt.check()
        except BaseException:
            self.kill()
            raise

    def map(self, fn: Callable, tasks: list, arrived: Callable[[int, Any], None]) -> None:
        """Run ``fn`` on every task, handing each result to ``arrived(index, result)`` as it comes.

        Ctrl-C is deferred to the loop (:class:`~aca_gym.agents.interrupts.DeferredInterrupt`, checked every
        0.1 s), so the KeyboardInterrupt never lands inside a pipe read or a caller's progress bar.
        """
        from multiprocessing.connection import wait

        from aca_gym.agents.interrupts import DeferredInterrupt

        queue = iter(enumerate(tasks))
        busy: dict[Any, int] = {}
        dead = {proc.sentinel: proc for proc in self.procs}

        def hand_out(conn: Any) -> None:
            for index, task in queue:
                conn.send((fn, index, task))
                busy[conn] = index
                return

        with DeferredInterrupt() as interrupt:
            for conn in self.conns:
                hand_out(conn)
            while busy:
                interrupt.check()
                for ready in wait([*busy, *dead], timeout=0.1):
                    if ready in dead:
                        proc = dead[ready]
                        raise RuntimeError(f"a worker process ended unexpectedly (exit code {proc.exitcode})")
                    index, ok, result = ready.recv()
                    del busy[ready]
                    if not ok:
                        raise result
                    arrived(index, result)
                    hand_out(ready)
            interrupt.check()

    def close(self, timeout: float = 5.0) -> None:
        """Ask the workers to finish (they close their envs as they exit), then kill what is left."""
        for conn in self.conns:
            try:
                conn.send(None)
            except OSError:
                pass
        for proc in self.procs:
            proc.join(timeout)
        self.kill()

    def kill(self) -> None:
        """SIGKILL every worker and reap it (prompt whatever the workers are doing)."""
        for proc in self.procs:
            if proc.pid is not None and proc.exitcode is None:
                proc.kill()
        for proc in self.procs:
            if proc.pid is not None:
                proc.join(5.0)
        for conn in self.conns:
            conn.close()
        self.procs, self.conns = [], []


def _ray_call(fn: Callable[[Any], Any], task: Any) -> Any:
    _ignore_sigint()
    return fn(task)


class Executor:
    """Runs ``fn(task)`` for many tasks on one backend; workers (and a local Ray) live until :meth:`close`.

    Parameters
    ----------
    backend : {"serial", "process", "ray"}
        See the module docstring.
    address : str, optional
        Ray cluster address (``ray`` only): ``auto``, ``HOST:PORT`` or ``ray://HOST:PORT``.
    jobs : int, optional
        Worker processes (``process``), CPUs of the local Ray, or the most Ray tasks in flight on a
        cluster; default: the CPU count (the cluster's on a cluster).
    """

    def __init__(self, backend: str = "serial", address: str | None = None, jobs: int | None = None):
        self.backend, self.address, self.jobs = check_backend(backend, address, jobs)
        self._pool: Any = None
        self._ray: Any = None
        self._ray_started = False
        self._remote: Any = None
        self._pending: dict[Any, int] = {}

    # -- lifecycle
    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def close(self) -> None:
        """Stop the worker processes and shut down a Ray this executor started; close this process's envs."""
        if self._pool is not None:
            self._pool.close()
            self._pool = None
        if self._ray_started:
            self._ray.shutdown()
            self._ray_started = False
        close_cached()

    @property
    def workers(self) -> int:
        """How many tasks run at once."""
        if self.backend == "serial":
            return 1
        if self.backend == "process":
            return self.jobs or os.cpu_count() or 1
        ray = self._start_ray()
        cpus = int(ray.cluster_resources().get("CPU", 1))
        return max(1, min(self.jobs, cpus) if self.jobs else cpus)

    # -- the one call
    def map(
        self, fn: Callable[[T], R], tasks: Sequence[T], on_result: Callable[[int, R], None] | None = None
    ) -> list[R]:
        """``[fn(t) for t in tasks]`` on this backend, in task order.

        Parameters
        ----------
        fn : callable
            A module-level function (picklable by reference) of one task.
        tasks : sequence
            Picklable tasks.
        on_result : callable, optional
            Called as ``on_result(index, result)`` in task order as results arrive (progress, per-episode
            lines).

        Raises
        ------
        MapInterrupted
            Ctrl-C, with the finished tasks' results (serial: those before the task Ctrl-C stopped).
        """
        tasks = list(tasks)
        if not tasks:
            return []
        if self.backend == "serial":
            out: list[Any] = []
            try:
                for i, task in enumerate(tasks):
                    out.append(fn(task))
                    if on_result is not None:
                        on_result(i, out[-1])
            except KeyboardInterrupt:
                raise MapInterrupted(out, list(range(len(out)))) from None
            return out
        done: dict[int, Any] = {}
        emitted = [0]

        def arrived(index: int, result: Any) -> None:
            done[index] = result
            while emitted[0] in done:
                if on_result is not None:
                    on_result(emitted[0], done[emitted[0]])
                emitted[0] += 1

        try:
            if self.backend == "process":
                self._map_process(fn, tasks, arrived)
            else:
                self._map_ray(fn, tasks, arrived)
        except KeyboardInterrupt:
            self._stop_after_interrupt()
            order = sorted(done)
            raise MapInterrupted([done[i] for i in order], order) from None
        return [done[i] for i in range(len(tasks))]

    def _map_process(self, fn: Callable, tasks: list, arrived: Callable[[int, Any], None]) -> None:
        if self._pool is None:
            self._pool = _Workers(self.workers)
        try:
            self._pool.map(fn, tasks, arrived)
        except BaseException:
            self._pool.kill()  # tasks may be in flight: these workers cannot serve the next map
            self._pool = None
            raise

    def _start_ray(self) -> Any:
        if self._ray is not None:
            return self._ray
        try:
            import ray
        except ImportError:
            raise ImportError(RAY_INSTALL_HINT) from None
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "logging_level": "ERROR", "log_to_driver": False}
            if self.address is not None:
                _check_reachable(self.address)
            try:
                if self.address is None:
                    ray.init(num_cpus=self.jobs or os.cpu_count() or 1, **kwargs)
                else:
                    ray.init(address=self.address, **kwargs)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                where = f"the Ray cluster at {self.address}" if self.address else "a local Ray"
                raise ValueError(f"could not start {where}: {' '.join(str(exc).split())[:300]}") from None
            self._ray_started = True
        self._ray = ray
        self._remote = ray.remote(num_cpus=1, max_retries=0)(_ray_call)
        return ray

    def _map_ray(self, fn: Callable, tasks: list, arrived: Callable[[int, Any], None]) -> None:
        ray = self._start_ray()
        window = 2 * self.workers
        pending = self._pending = {}
        queue = iter(enumerate(tasks))
        for index, task in queue:
            pending[self._remote.remote(fn, task)] = index
            if len(pending) >= window:
                break
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                arrived(pending.pop(ref), ray.get(ref))
            for index, task in queue:
                pending[self._remote.remote(fn, task)] = index
                break

    def _stop_after_interrupt(self) -> None:
        if self._pool is not None:
            self._pool.kill()
            self._pool = None
        # No ray.cancel: a cancel that races a task's completion aborts the driver inside Ray's core worker
        # ("Tried to complete task that was not pending", ray-project/ray PR 54798; seen with Ray 2.61 in 1 of
        # 6 Ctrl-C runs here).  A local Ray is shut down below (close) with its workers; on a cluster the
        # tasks in flight (at most 2 x workers, one episode each) finish there and their results are dropped.
        self._pending = {}


def map_episodes(
    fn: Callable[[T], R],
    tasks: Sequence[T],
    backend: str = "serial",
    address: str | None = None,
    jobs: int | None = None,
    on_result: Callable[[int, R], None] | None = None,
) -> list[R]:
    """``[fn(t) for t in tasks]`` on ``backend``, in task order (:meth:`Executor.map` of a fresh executor)."""
    with Executor(backend, address, jobs) as executor:
        return executor.map(fn, tasks, on_result)


# ---------------------------------------------------------------------------------------------- env specs
@dataclass(frozen=True)
class EnvSpec:
    """What a worker needs to build an episode's env (picklable, JSON-like).

    Parameters
    ----------
    scenario : str
        Bundled scenario name or YAML path (a path must exist on the workers).
    shield : mapping, optional
        :class:`~aca_gym.shields.ACAShield` keyword arguments (``{"config": ShieldConfig}`` or a battery
        variant); None: unshielded.
    episode_seconds : float, optional
        Flight time before truncation (s); the env's 30 s if None.
    vehicle, room : mapping, optional
        The vehicle's / room's full config (``to_dict()``); the scenario's if None.
    disturbances : mapping
        The env's faults; empty: none.
    sensor : str or mapping, optional
        The env's on-board sensor (``"lidar"``, ``"depth"`` or a mapping); None: none.
    render_mode : str, optional
        ``"rgb_array"`` to record frames.
    """

    scenario: str = "default"
    shield: Mapping[str, Any] | None = None
    episode_seconds: float | None = None
    vehicle: Mapping[str, Any] | None = None
    room: Mapping[str, Any] | None = None
    disturbances: Mapping[str, Any] = field(default_factory=dict)
    render_mode: str | None = None
    sensor: str | Mapping[str, Any] | None = None

    def key(self) -> str:
        """A stable text key (the worker's env cache)."""
        return json.dumps(asdict(self), sort_keys=True, default=_plain)

    def make_env(self) -> Any:
        """The env: :func:`aca_gym.agents.factory.make_env` unshielded, then ``ACAShield(env, **shield)``."""
        from aca_gym.agents.factory import make_env

        kwargs: dict[str, Any] = {}
        if self.vehicle is not None:
            from aca_gym.vehicle import VehicleConfig

            kwargs["vehicle"] = VehicleConfig.from_dict(dict(self.vehicle), where="vehicle")
        if self.room is not None:
            kwargs["room"] = dict(self.room)
        if self.disturbances:
            kwargs["disturbances"] = dict(self.disturbances)
        if self.sensor is not None:
            kwargs["sensor"] = self.sensor if isinstance(self.sensor, str) else dict(self.sensor)
        env = make_env(
            self.scenario, shield=False, episode_seconds=self.episode_seconds, render_mode=self.render_mode, **kwargs
        )
        if self.shield is None:
            return env
        from aca_gym.shields import ACAShield

        return ACAShield(env, **dict(self.shield))


def _plain(value: Any) -> Any:
    to_dict = getattr(value, "to_dict", None)
    return to_dict() if callable(to_dict) else repr(value)


_CACHE: OrderedDict[Any, Any] = OrderedDict()


def cached(key: Any, build: Callable[[], Any]) -> Any:
    """This process's object for ``key`` (an env, or an env with its policy), built by ``build()`` once.

    The last :data:`CACHE_SIZE` are kept; an evicted object with ``close()`` (an env) is closed.
    """
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    obj = _CACHE[key] = build()
    while len(_CACHE) > CACHE_SIZE:
        _close(_CACHE.popitem(last=False)[1])
    return obj


def close_cached() -> None:
    """Close and forget every object :func:`cached` holds in this process."""
    while _CACHE:
        _close(_CACHE.popitem(last=False)[1])


def _close(obj: Any) -> None:
    for item in obj if isinstance(obj, tuple) else (obj,):
        close = getattr(item, "close", None)
        if callable(close):
            close()


# ---------------------------------------------------------------------------------------------- CLI
def add_backend_arguments(parser: argparse.ArgumentParser, *, jobs_help: str | None = None) -> None:
    """``--backend serial|process|ray``, ``--address ADDR`` and ``--jobs J`` on a command's parser."""

    positive = int_at_least(1)
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default=None,
        help="where episodes run: serial (this process, the default), process (spawned processes) or ray "
        '(pip install "aca-gym[ray]"); the results do not depend on it',
    )
    parser.add_argument(
        "--address",
        default=None,
        metavar="ADDR",
        help="--backend ray: the cluster (auto, HOST:PORT or ray://HOST:10001); default: a local Ray",
    )
    parser.add_argument(
        "--jobs",
        type=positive,
        default=None,
        metavar="J",
        help=jobs_help or "workers (process), CPUs of the local Ray, tasks in flight on a cluster (default: CPUs)",
    )


def backend_from_args(args: argparse.Namespace) -> tuple[str, str | None, int | None]:
    """``(backend, address, jobs)`` from :func:`add_backend_arguments`'s flags, validated; errors name the flag.

    Without ``--backend``: ``serial``, or ``process`` when ``--jobs`` > 1 (``--jobs`` alone meant processes
    before there were backends).

    Raises
    ------
    ValueError
        ``--backend``/``--address``/``--jobs`` out of range, or ``--backend ray`` without Ray installed.
    """
    backend = args.backend or ("process" if args.jobs is not None and args.jobs > 1 else "serial")
    try:
        checked = check_backend(backend, args.address, args.jobs)
    except ValueError as exc:
        flag = "--address" if args.address is not None else "--backend"
        raise ValueError(f"{flag}: {exc}") from None
    if backend == "ray":
        try:
            import ray  # noqa: F401  (found out before any work, as one line)
        except ImportError:
            raise ValueError(f"--backend ray: {RAY_INSTALL_HINT}") from None
    return checked
