"""The runs behind ``aca-gym rollout`` and ``aca-gym evaluate``: build env and policy, fly, summarise, write.

Kept apart from the CLI so that benchmarks and tests call the same code the command line does.
"""

from __future__ import annotations

import csv
import io
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from aca_gym.agents.backends import EnvSpec, Executor, MapInterrupted, cached, check_backend
from aca_gym.agents.evaluation import (
    CSV_COLUMNS,
    EpisodeRecord,
    EvaluationInterrupted,
    csv_row,
    evaluate,
    run_episode,
    summarize_run,
)
from aca_gym.agents.factory import make_env, shield_settings
from aca_gym.agents.policies import check_policy, load_policy
from aca_gym.atomic import atomic_path, check_output_path, write_json_atomic, write_text_atomic
from aca_gym.config import config_file
from aca_gym.metrics import format_fixed

__all__ = [
    "evaluate_runs",
    "EpisodeTask",
    "fly_episode",
    "RunsInterrupted",
    "write_runs_json",
    "write_runs_csv",
    "write_video",
    "check_video_path",
    "format_episode_line",
    "shield_record",
    "format_shield_flown",
    "shield_name",
]

VIDEO_SUFFIXES = (".mp4", ".gif")


class RunsInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`evaluate_runs`: ``runs`` and ``records`` hold what was finished (a run cut short
    is summarised over its finished episodes; a run with none is left out)."""

    def __init__(self, runs: list[dict[str, Any]], records: list[list[EpisodeRecord]]):
        super().__init__(f"interrupted after {sum(len(r) for r in records)} finished episodes")
        self.runs = runs
        self.records = records


def shield_name(config: str | Path | Mapping[str, Any] | None) -> str:
    """The name a result records for a shield config: the bundled name or path given, ``custom`` for a
    mapping, ``default`` for None."""
    if config is None:
        return "default"
    return str(config) if isinstance(config, (str, Path)) else "custom"


def shield_record(name: str | None, settings: Any) -> dict[str, Any]:
    """Which shield flew, for every result: ``shield`` (its name, None when off), ``shield_hash`` (the first
    12 hex digits of the SHA-256 of the canonical JSON of ``settings.to_dict()``) and ``shield_settings``
    (that dict); all None when ``name`` is None."""
    if name is None or settings is None:
        return {"shield": None, "shield_hash": None, "shield_settings": None}
    import hashlib
    import json

    values = settings.to_dict() if hasattr(settings, "to_dict") else dict(settings)
    canonical = json.dumps(values, sort_keys=True, separators=(",", ":"))
    digest = hashlib.sha256(canonical.encode()).hexdigest()[:12]
    return {"shield": str(name), "shield_hash": digest, "shield_settings": values}


def format_shield_flown(record: dict[str, Any]) -> str:
    """``shield on: NAME, settings HASH`` for a record of :func:`aca_gym.agents.runs.shield_record`, or
    ``shield off`` (the replays' wording)."""
    if record.get("shield") is None:
        return "shield off"
    return f"shield on: {record['shield']}, settings {record['shield_hash']}"


def check_video_path(path: str | Path) -> Path:
    """Validate a video target before anything runs: its suffix, and that it can be written."""
    path = Path(path)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"{path}: a video file must end in {' or '.join(VIDEO_SUFFIXES)}")
    return check_output_path(path)


def write_video(path: str | Path, frames: Sequence[Any], fps: float = 50.0) -> Path:
    """Write rgb frames (H, W, 3) uint8 to an mp4 (imageio-ffmpeg) or gif, atomically."""
    import imageio.v2 as imageio

    path = check_video_path(path)
    if not frames:
        raise ValueError("no frames to write (was the env made with render_mode='rgb_array'?)")
    with atomic_path(path) as tmp:
        if path.suffix.lower() == ".gif":
            imageio.mimsave(tmp, list(frames), duration=1000.0 / fps, loop=0)
        else:
            # 8-pixel blocks fit the default 480 x 360 frames without resizing (h264 wants even sizes).
            imageio.mimsave(tmp, list(frames), fps=fps, macro_block_size=8)
    return path


def format_episode_line(rec: EpisodeRecord, index: int) -> str:
    """``episode i  seed s  steps n  collision yes/no  min clearance m  return r`` (aca-gym rollout)."""
    return (
        f"episode {index:3d}  seed {rec.seed:6d}  steps {rec.steps:5d}  collision "
        f"{'yes' if rec.collision else 'no ':3s}  success {'yes' if rec.success else 'no ':3s}  "
        f"min clearance {format_fixed(rec.min_clearance, 3, 7)} m  return {rec.episode_return:9.2f}"
    )


def _check_run_inputs(
    policy: str, episodes: Any, seed: Any, scenario: str, algo: str | None, video: str | Path | None
) -> None:
    """Every input of :func:`evaluate_runs` that can be checked before an env exists."""
    if not isinstance(episodes, int) or isinstance(episodes, bool) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    if video is not None:
        check_video_path(video)
    check_policy(policy, algo)
    config_file("scenarios", scenario)


class _Progress:
    """The per-episode hook of a run: a tqdm bar on stderr (opened on first use) and the caller's hook."""

    def __init__(self, enabled: bool, total: int, desc: str, on_episode: Callable[[EpisodeRecord, int], None] | None):
        self.enabled, self.total, self.desc, self.on_episode = enabled, total, desc, on_episode
        self.bar: Any = None
        self.records: list[EpisodeRecord] = []
        self.shielded = False

    def start_run(self, shielded: bool) -> None:
        """A new run begins (opens the bar once the inputs proved good, so errors stay one line)."""
        self.records, self.shielded = [], shielded
        if self.enabled and self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=self.total, file=sys.stderr, unit="ep", leave=False, desc=self.desc)

    def __call__(self, rec: EpisodeRecord) -> None:
        self.records.append(rec)
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix_str(
                f"shield {'on' if self.shielded else 'off'}, collisions {sum(r.collision for r in self.records)}"
            )
        if self.on_episode is not None:
            self.on_episode(rec, len(self.records) - 1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _fly_run(
    policy: str,
    *,
    scenario: str,
    shielded: bool,
    settings: Any,
    algo: str | None,
    seed: int,
    episodes: int,
    episode_seconds: float | None,
    record: bool,
    progress: _Progress,
    sensor: str | None = None,
) -> list[EpisodeRecord]:
    """One run: build the env and the policy, fly ``episodes`` episodes, close the env."""
    env = make_env(
        scenario,
        shield=shielded,
        shield_config=settings,
        episode_seconds=episode_seconds,
        render_mode="rgb_array" if record else None,
        **({"sensor": sensor} if sensor is not None else {}),
    )
    try:
        agent = load_policy(policy, env, algo=algo, seed=seed)
        progress.start_run(shielded)
        return evaluate(env, agent, episodes, seed, video_episodes=1 if record else 0, on_episode=progress)
    finally:
        env.close()


@dataclass(frozen=True)
class EpisodeTask:
    """One episode of a run, for a worker: the env to build, the policy (loaded with the run's seed) and the
    episode's seed.  ``record`` keeps the episode's frames (the env then renders ``rgb_array``)."""

    spec: EnvSpec
    policy: str
    algo: str | None
    run_seed: int
    seed: int
    record: bool = False


def _build_env_and_policy(task: EpisodeTask) -> tuple[Any, Any]:
    env = task.spec.make_env()
    try:
        return env, load_policy(task.policy, env, algo=task.algo, seed=task.run_seed)
    except BaseException:
        env.close()
        raise


def fly_episode(task: EpisodeTask) -> EpisodeRecord:
    """Fly one :class:`EpisodeTask` (in any process; the env and policy are built once per worker)."""
    key = (task.spec.key(), task.policy, task.algo, task.run_seed)
    env, agent = cached(key, lambda: _build_env_and_policy(task))
    return run_episode(env, agent, task.seed, record_frames=task.record)


def _run_spec(
    shielded: bool, settings: Any, episode_seconds: float | None, scenario: str, sensor: str | None = None
) -> EnvSpec:
    """The env of one run of :func:`evaluate_runs`, as :func:`_fly_run` builds it."""
    return EnvSpec(
        scenario=scenario,
        shield={"config": settings} if shielded else None,
        episode_seconds=episode_seconds,
        sensor=sensor,
    )


def _fly_runs_on(
    executor: Executor,
    policy: str,
    *,
    scenario: str,
    shields: Sequence[bool],
    settings: Any,
    algo: str | None,
    seed: int,
    episodes: int,
    episode_seconds: float | None,
    record: bool,
    progress: _Progress,
    sensor: str | None = None,
) -> tuple[list[list[EpisodeRecord]], bool]:
    """Every run's episodes as tasks on ``executor``; the records per run, and whether Ctrl-C stopped it
    (then each run holds its finished episodes, in seed order)."""
    tasks = []
    for k, shielded in enumerate(shields):
        spec = _run_spec(shielded, settings, episode_seconds, scenario, sensor)
        for i in range(episodes):
            rec_this = record and k == 0 and i == 0
            task_spec = replace(spec, render_mode="rgb_array") if rec_this else spec
            tasks.append(EpisodeTask(task_spec, policy, algo, seed, seed + i, rec_this))

    def arrived(index: int, rec: EpisodeRecord) -> None:
        if index % episodes == 0:
            progress.start_run(shields[index // episodes])
        progress(rec)

    try:
        flat, indices, interrupted = executor.map(fly_episode, tasks, on_result=arrived), range(len(tasks)), False
    except MapInterrupted as exc:
        flat, indices, interrupted = exc.results, exc.indices, True
    per_run: list[list[EpisodeRecord]] = [[] for _ in shields]
    for index, rec in zip(indices, flat, strict=True):
        per_run[index // episodes].append(rec)
    return per_run, interrupted


def evaluate_runs(
    policy: str,
    *,
    episodes: int,
    seed: int = 0,
    scenario: str = "default",
    shields: Sequence[bool] = (True,),
    tau: float | None = None,
    shield_config: str | Path | Mapping[str, Any] | None = None,
    algo: str | None = None,
    episode_seconds: float | None = None,
    video: str | Path | None = None,
    progress: bool = False,
    on_episode: Callable[[EpisodeRecord, int], None] | None = None,
    backend: str = "serial",
    address: str | None = None,
    jobs: int | None = None,
    perception: str | None = None,
    sensor: str | None = None,
) -> tuple[list[dict[str, Any]], list[list[EpisodeRecord]]]:
    """Evaluate a policy once per entry of ``shields`` (True: shielded) on the same seeds.

    Parameters
    ----------
    policy : str
        Operator name, ``pretrained`` or an SB3 zip path.
    episodes : int
        Episodes per run (>= 1); episode ``i`` uses seed ``seed + i``.
    shields : sequence of bool
        One run per entry; ``(True, False)`` is ``--compare``.
    tau : float, optional
        Shield horizon (s) overriding the shield config's.
    shield_config : str, Path or mapping, optional
        Shield config (bundled name or YAML path); ``default`` if None.
    episode_seconds : float, optional
        Flight time before truncation (s); the env's 30 s if None.
    video : path, optional
        Record the first episode of the first run to this mp4/gif.
    progress : bool
        Show a tqdm progress bar on stderr.
    on_episode : callable, optional
        Called as ``on_episode(record, index)`` after every episode (in seed order on every backend).
    backend : {"serial", "process", "ray"}
        Where the episodes fly (:mod:`aca_gym.agents.backends`); the runs are the same on every backend.
    address : str, optional
        Ray cluster address (``backend="ray"``); a local Ray if None.
    jobs : int, optional
        Workers of the process / ray backend (default: the CPU count).
    perception : {"oracle", "sensed"}, optional
        The shield's obstacles, overriding the shield config's: the env's true facets, or the shield's own
        voxel map from the env's on-board sensor.
    sensor : str, optional
        The env's on-board sensor (``"lidar"``, ``"depth"`` or a YAML path); with a sensed shield and none
        given, ``"lidar"``.

    Returns
    -------
    runs : list of dict
        One summary per run (:func:`~aca_gym.agents.evaluation.summarize_run`).
    records : list of list of EpisodeRecord
        The episodes of each run.

    Raises
    ------
    RunsInterrupted
        On Ctrl-C, with the runs and episodes finished so far (the video is still written if its episode
        finished).
    """
    _check_run_inputs(policy, episodes, seed, scenario, algo, video)
    check_backend(backend, address, jobs)
    settings = shield_settings(shield_config, tau=tau, perception=perception) if any(shields) else None
    if settings is not None:
        from aca_gym.numba_cache import announce_cold_cache

        announce_cold_cache()  # the inputs are good: say why the first episode takes a minute
    if sensor is None and settings is not None and settings.perception == "sensed":
        sensor = "lidar"  # the sensed shield needs readings: the bundled lidar unless a sensor is named
    name = shield_name(shield_config)
    runs: list[dict[str, Any]] = []
    all_records: list[list[EpisodeRecord]] = []
    hook = _Progress(progress, episodes * len(shields), f"{policy} on {scenario}", on_episode)
    interrupted = False
    if backend != "serial":
        try:
            with Executor(backend, address, jobs) as executor:
                per_run, interrupted = _fly_runs_on(
                    executor,
                    policy,
                    scenario=scenario,
                    shields=shields,
                    settings=settings,
                    algo=algo,
                    seed=seed,
                    episodes=episodes,
                    episode_seconds=episode_seconds,
                    record=video is not None,
                    progress=hook,
                    sensor=sensor,
                )
        finally:
            hook.close()
        for shielded, records in zip(shields, per_run, strict=True):
            _add_run(runs, all_records, records, policy, scenario, shielded and name, seed, settings)
        return _finish_runs(runs, all_records, video, interrupted)
    try:
        for k, shielded in enumerate(shields):
            try:
                records = _fly_run(
                    policy,
                    scenario=scenario,
                    shielded=shielded,
                    settings=settings,
                    algo=algo,
                    seed=seed,
                    episodes=episodes,
                    episode_seconds=episode_seconds,
                    record=video is not None and k == 0,
                    progress=hook,
                    sensor=sensor,
                )
            except EvaluationInterrupted as exc:
                records, interrupted = exc.records, True
            _add_run(runs, all_records, records, policy, scenario, shielded and name, seed, settings)
            if interrupted:
                break
    finally:
        hook.close()
    return _finish_runs(runs, all_records, video, interrupted)


def _add_run(
    runs: list[dict[str, Any]],
    all_records: list[list[EpisodeRecord]],
    records: list[EpisodeRecord],
    policy: str,
    scenario: str,
    shield: str | bool,
    seed: int,
    settings: Any,
) -> None:
    """Append a run's summary and records (a run with no finished episode is left out); ``shield`` is the
    shield's name, or False when off."""
    if records:
        tau = settings.tau if shield else None
        which = shield_record(shield or None, settings)
        runs.append(summarize_run(records, policy=policy, scenario=scenario, seed=seed, tau=tau, **which))
        all_records.append(records)


def _finish_runs(
    runs: list[dict[str, Any]], all_records: list[list[EpisodeRecord]], video: str | Path | None, interrupted: bool
) -> tuple[list[dict[str, Any]], list[list[EpisodeRecord]]]:
    """Write the video (if its episode finished), then return the runs or raise :class:`RunsInterrupted`."""
    if video is not None and all_records and all_records[0][0].frames:
        write_video(video, all_records[0][0].frames)
        for rec in all_records[0]:
            rec.frames = []
    if interrupted:
        raise RunsInterrupted(runs, all_records)
    return runs, all_records


def write_runs_json(path: str | Path, runs: list[dict[str, Any]], **meta: Any) -> Path:
    """``{"runs": [...], **meta}`` to ``path``, atomically."""
    return write_json_atomic(path, {"runs": runs, **meta})


def write_runs_csv(path: str | Path, runs: list[dict[str, Any]]) -> Path:
    """One row per run with :data:`~aca_gym.agents.evaluation.CSV_COLUMNS`, atomically."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(CSV_COLUMNS), lineterminator="\n")
    writer.writeheader()
    for run in runs:
        writer.writerow(csv_row(run))
    return write_text_atomic(path, buf.getvalue())
