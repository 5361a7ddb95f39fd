"""What the sensed shield believed (aca_gym.agents.belief_plot): the slice per episode, its plot, the video inset."""

import numpy as np
import pytest

from aca_gym.agents.belief_plot import (
    BELIEF_COLOURS,
    FREE,
    OCCUPIED,
    SHADOW,
    BeliefSlice,
    belief_paths,
    find_sensed_map,
    overlay_belief,
    take_belief,
)
from aca_gym.agents.evaluation import run_episode
from aca_gym.agents.factory import make_env, shield_settings
from aca_gym.agents.operators import make_operator
from aca_gym.agents.plots import plot_episodes
from aca_gym.agents.runs import evaluate_runs


@pytest.fixture(scope="module")
def sensed_env():
    env = make_env("default", shield_config=shield_settings(perception="sensed"), episode_seconds=3.0, sensor="lidar")
    yield env
    env.close()


def _beeline(env):
    base = env.unwrapped
    return make_operator("reckless-beeline", base.room, base.command_limits)


def test_the_slice_is_the_shields_map_at_the_paths_median_altitude(sensed_env):
    rec = run_episode(sensed_env, _beeline(sensed_env), seed=4)
    belief = rec.belief
    assert isinstance(belief, BeliefSlice) and belief.labels.dtype == np.uint8
    assert belief.labels.nbytes < 100_000, "a compact copy of one layer, not the map"
    vm = find_sensed_map(sensed_env).map
    res = vm.resolution
    assert abs(belief.z - np.median(rec.positions[:, 2])) <= res / 2 + 1e-12
    assert belief.frames == find_sensed_map(sensed_env).frames >= 2
    # The same layer read from the map's public views, cropped to the slice's extent.
    k = int(np.floor((belief.z - vm.corner[2]) / res))
    i0 = int(round((belief.extent[0] - vm.corner[0]) / res))
    j0 = int(round((belief.extent[2] - vm.corner[1]) / res))
    ny, nx = belief.labels.shape
    known = vm.known_free()[i0 : i0 + nx, j0 : j0 + ny, k].T
    occupied = (vm.logodds[i0 : i0 + nx, j0 : j0 + ny, k] > 0).T
    np.testing.assert_array_equal(belief.labels == FREE, known)
    np.testing.assert_array_equal(belief.labels == OCCUPIED, occupied)
    assert {FREE, SHADOW, OCCUPIED} <= set(np.unique(belief.labels).tolist())
    # The whole layer outside the crop holds nothing seen.
    whole = take_belief(sensed_env, belief.z, crop=False)
    assert whole.labels.shape == vm.shape[1::-1]
    assert (whole.labels != SHADOW).sum() == (belief.labels != SHADOW).sum()
    # Occupied voxels lie on the true surfaces (the room's walls at this height), within a voxel or two.
    cols, rows = np.nonzero(belief.labels.T == OCCUPIED)
    centres = np.c_[belief.extent[0] + (cols + 0.5) * res, belief.extent[2] + (rows + 0.5) * res]
    room = rec.room
    for x, y in centres:
        assert abs(room.signed_distance(np.array([x, y, belief.z]))) <= 2.5 * res


def test_no_slice_without_a_sensed_shield_and_bad_heights_are_refused(sensed_env):
    plain = make_env("default", shield=True, episode_seconds=0.5)
    try:
        rec = run_episode(plain, _beeline(plain), seed=0)
        assert rec.belief is None and take_belief(plain, 1.0) is None
    finally:
        plain.close()
    with pytest.raises(ValueError, match="z = nan"):
        take_belief(sensed_env, float("nan"))
    with pytest.raises(ValueError, match="window"):
        take_belief(sensed_env, 1.0, window=(1.0, 0.0, 0.0, 1.0))


def test_evaluate_plot_writes_one_map_per_sensed_episode_and_none_for_the_oracle(tmp_path):
    runs, records = evaluate_runs(
        "reckless-wall", episodes=2, seed=3, shields=(True, False), episode_seconds=2.0, perception="sensed"
    )
    assert all(r.belief is not None for r in records[0]) and all(r.belief is None for r in records[1])
    path = tmp_path / "eval.png"
    labelled = [("shield on", records[0]), ("shield off", records[1])]
    assert plot_episodes(labelled, path) == path
    maps = sorted(p.name for p in tmp_path.iterdir())
    assert maps == ["eval.png", "eval_map_ep0.png", "eval_map_ep1.png"]
    assert all((tmp_path / m).read_bytes()[:4] == b"\x89PNG" for m in maps)
    oracle = tmp_path / "oracle"
    oracle.mkdir()
    _, oracle_records = evaluate_runs("reckless-wall", episodes=1, seed=3, episode_seconds=1.0)
    plot_episodes([("shield on", oracle_records[0])], oracle / "o.png")
    assert sorted(p.name for p in oracle.iterdir()) == ["o.png"]


def test_the_slice_comes_back_from_process_workers_unchanged():
    kwargs = dict(episodes=2, seed=1, episode_seconds=1.5, perception="sensed")
    _, serial = evaluate_runs("reckless-beeline", **kwargs)
    _, spawned = evaluate_runs("reckless-beeline", backend="process", jobs=2, **kwargs)
    for a, b in zip(serial[0], spawned[0], strict=True):
        np.testing.assert_array_equal(a.belief.labels, b.belief.labels)
        assert a.belief.extent == b.belief.extent and a.belief.z == b.belief.z


def test_belief_paths_follow_the_plot_path():
    assert [p.name for p in belief_paths("out/run.png", 2)] == ["run_map_ep0.png", "run_map_ep1.png"]
    assert belief_paths("a.svg", 1, run=1)[0].name == "a_map_run1_ep0.svg"


def test_the_video_inset_shows_the_slice_and_the_vehicle_and_leaves_the_rest_of_the_frame():
    labels = np.full((20, 40), FREE, dtype=np.uint8)
    labels[:, :5] = OCCUPIED
    labels[15:, :] = SHADOW
    belief = BeliefSlice(labels, (0.0, 4.0, 0.0, 2.0), 1.0, 0.1, 3)
    frame = np.full((360, 480, 3), 7, dtype=np.uint8)
    out = overlay_belief(frame, belief, position=(2.0, 0.5))
    assert out.shape == frame.shape and not np.shares_memory(out, frame) and np.all(frame == 7)
    rows, cols = np.nonzero(np.any(out != 7, axis=2))
    assert rows.min() == 3 and cols.min() == 3, "a white frame from pixel 3, the inset from pixel 4"
    inset = out[4 : rows.max(), 4 : cols.max()]
    assert inset.shape[1] == 240 and inset.shape[0] == 120, "at most half the frame wide, the slice's 2:1 kept"
    colours = {tuple(c) for c in inset.reshape(-1, 3)}
    assert {tuple(c) for c in BELIEF_COLOURS} <= colours and (31, 119, 180) in colours
    assert tuple(inset[0, -1]) == tuple(BELIEF_COLOURS[SHADOW]), "top row of the inset = largest y (shadow)"
    assert tuple(inset[-1, 0]) == tuple(BELIEF_COLOURS[OCCUPIED]) and tuple(inset[-1, -1]) == tuple(
        BELIEF_COLOURS[FREE]
    )
    assert rows.max() == 4 + 120 and cols.max() == 4 + 240


def test_a_sensed_video_frame_carries_the_inset():
    env = make_env(
        "default",
        shield_config=shield_settings(perception="sensed"),
        episode_seconds=0.2,
        sensor="lidar",
        render_mode="rgb_array",
    )
    try:
        rec = run_episode(env, _beeline(env), seed=0, record_frames=True)
        plain = env.render()
    finally:
        env.close()
    corner = rec.frames[-1][10:60, 10:60].reshape(-1, 3)
    assert {tuple(c) for c in corner} <= {tuple(c) for c in BELIEF_COLOURS} | {(31, 119, 180)}
    assert not np.array_equal(rec.frames[-1][10:60, 10:60], plain[10:60, 10:60])
