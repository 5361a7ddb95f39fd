"""The runs behind ``aca-gym rollout`` and ``aca-gym evaluate``: build env and policy, fly, summarise, write.

Kept apart from the CLI so that benchmarks and tests call the same code the command line does.
"""

from __future__ import annotations

import csv
import io
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from aca_gym.agents.evaluation import CSV_COLUMNS, EpisodeRecord, csv_row, evaluate, summarize_run
from aca_gym.agents.factory import make_env, shield_settings
from aca_gym.agents.policies import check_policy, load_policy

from aca_gym.atomic import atomic_path, write_json_atomic, write_text_atomic
from aca_gym.config import config_file
from aca_gym.metrics import format_fixed

__all__ = ["evaluate_runs", "write_runs_json", "write_runs_csv", "write_video", "check_video_path",
           "format_episode_line"]

VIDEO_SUFFIXES = (".mp4", ".gif")


def check_video_path(path: str | Path) -> Path:
    """Validate a ``--video`` target before anything runs (suffix, and the mp4 writer being installed)."""
    path = Path(path)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"--video {path}: the file must end in {' or '.join(VIDEO_SUFFIXES)}")
    if path.suffix.lower() == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise ValueError(f"--video {path}: writing mp4 needs the imageio-ffmpeg package "
                             f"(pip install imageio-ffmpeg), or write a .gif instead") from None
    return path


def write_video(path: str | Path, frames: Sequence[Any], fps: float = 50.0) -> Path:
    """Write rgb frames (H, W, 3) uint8 to an mp4 or gif, atomically."""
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
    return (f"episode {index:3d}  seed {rec.seed:6d}  steps {rec.steps:5d}  collision "
            f"{'yes' if rec.collision else 'no ':3s}  success {'yes' if rec.success else 'no ':3s}  "
            f"min clearance {format_fixed(rec.min_clearance, 3, 7)} m  return {rec.episode_return:9.2f}")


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
        Called as ``on_episode(record, index)`` after every episode.

    Returns
    -------
    runs : list of dict
        One summary per run (:func:`~aca_gym.agents.evaluation.summarize_run`).
    records : list of list of EpisodeRecord
        The episodes of each run.
    """
    if not isinstance(episodes, int) or isinstance(episodes, bool) or episodes < 1:
        raise ValueError(f"--episodes must be an integer >= 1, got {episodes!r}")
    if not isinstance(seed, int) or seed < 0:
        raise ValueError(f"--seed must be an integer >= 0, got {seed!r}")
    if video is not None:
        check_video_path(video)
    check_policy(policy, algo)
    config_file("scenarios", scenario)
    settings = shield_settings(shield_config, tau=tau) if any(shields) else None
    runs, all_records = [], []
    bar = None
    try:
        for k, shielded in enumerate(shields):
            env = make_env(scenario, shield=shielded, shield_config=settings, episode_seconds=episode_seconds,
                           render_mode="rgb_array" if (video is not None and k == 0) else None)
            try:
                agent = load_policy(policy, env, algo=algo, seed=seed)
                if progress and bar is None:  # only once the inputs proved good: errors stay one line
                    from tqdm import tqdm

                    bar = tqdm(total=episodes * len(shields), file=sys.stderr, unit="ep", leave=False,
                               desc=f"{policy} on {scenario}")
                records_so_far: list[EpisodeRecord] = []

                def done(rec: EpisodeRecord) -> None:
                    records_so_far.append(rec)
                    if bar is not None:
                        bar.update(1)
                        bar.set_postfix_str(f"shield {'on' if shielded else 'off'}, collisions "
                                            f"{sum(r.collision for r in records_so_far)}")
                    if on_episode is not None:
                        on_episode(rec, len(records_so_far) - 1)

                records = evaluate(env, agent, episodes, seed, video_episodes=1 if (video and k == 0) else 0,
                                   on_episode=done)
            finally:
                env.close()
            extra = {"tau": settings.tau if shielded else None}
            runs.append(summarize_run(records, policy=policy, scenario=scenario, shield=shielded, seed=seed,
                                      **extra))
            all_records.append(records)
    finally:
        if bar is not None:
            bar.close()
    if video is not None:
        write_video(video, all_records[0][0].frames)
        for rec in all_records[0]:
            rec.frames = []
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
