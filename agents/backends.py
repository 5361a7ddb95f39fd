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

Ctrl-C: the serial backend lets KeyboardInterrupt through (the episode loops defer it to a step
boundary, :mod:`aca_gym.agents.interrupts`); the process and ray backends stop their workers (workers
ignore SIGINT; a local Ray is shut down, on a cluster the few tasks in flight finish and are dropped) and
raise :class:`MapInterrupted` holding the tasks that finished.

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
    """Pool initializer: Ctrl-C reaches the whole process group; only the driver acts on it."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _indexed(item: tuple[Callable[[Any], Any], int, Any]) -> tuple[int, Any]:
    fn, index, task = item
    return index, fn(task)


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
            self._pool.terminate()
            self._pool.join()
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
            Ctrl-C on the process or ray backend, with the finished tasks' results.
        """
        tasks = list(tasks)
        if not tasks:
            return []
        if self.backend == "serial":
            out = []
            for i, task in enumerate(tasks):
                out.append(fn(task))
                if on_result is not None:
                    on_result(i, out[-1])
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
            import multiprocessing

            self._pool = multiprocessing.get_context("spawn").Pool(self.workers, initializer=_ignore_sigint)
        items = [(fn, i, t) for i, t in enumerate(tasks)]
        for index, result in self._pool.imap_unordered(_indexed, items, chunksize=1):
            arrived(index, result)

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
            self._pool.terminate()
            self._pool.join()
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
