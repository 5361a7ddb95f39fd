"""The shield's voxel map (aca_gym.shields.perception) from synthetic contract-8 ray readings."""

from __future__ import annotations

import numpy as np
import pytest

from aca_gym.shields.perception import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    MapGeometry,
    SensedMap,
    VoxelMap,
    check_reading,
)

ROOM = np.array([6.0, 5.0, 3.0])
PILLAR = (np.array([3.0, 2.0, 0.0]), np.array([3.4, 2.4, 3.0]))
MAX_RANGE = 5.0


def lidar(beams: int = 64, rows: int = 8, low: float = -np.pi / 6, high: float = np.pi / 6) -> np.ndarray:
    """Unit directions (rows * beams, 3) of a level lidar (the env's layout)."""
    e, a = np.meshgrid(np.linspace(low, high, rows), 2 * np.pi * np.arange(beams) / beams, indexing="ij")
    return np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)


def cast(origin: np.ndarray, dirs: np.ndarray, boxes=(PILLAR,), max_range: float = MAX_RANGE) -> np.ndarray:
    """Exact ranges (m) inside the box room ROOM with solid ``boxes``, capped at ``max_range``."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs
        best = np.min(np.maximum((0.0 - origin) * inv, (ROOM - origin) * inv), axis=1)
        for lo, hi in boxes:
            a, b = (lo - origin) * inv, (hi - origin) * inv
            near = np.max(np.minimum(a, b), axis=1)
            far = np.min(np.maximum(a, b), axis=1)
            best = np.where((near <= far) & (near > 0) & (near < best), near, best)
    return np.minimum(best, max_range)


def reading(origin, dirs=None, boxes=(PILLAR,), fresh=True):
    dirs = lidar() if dirs is None else dirs
    origin = np.asarray(origin, dtype=np.float64)
    return {
        "kind": "lidar",
        "fresh": fresh,
        "time": 0.0,
        "origin": origin,
        "directions": dirs,
        "ranges": cast(origin, dirs, boxes),
        "max_range": MAX_RANGE,
    }


START = np.array([1.0, 2.2, 1.5])


@pytest.fixture(scope="module")
def sensed() -> SensedMap:
    m = SensedMap()
    m.reset(START, reading(START))
    return m


def test_wall_seen_by_rays_is_occupied_space_before_it_free_behind_unknown(sensed):
    vm = sensed.map
    # The +x ray (row at +4.3 deg) ends on the pillar's face x = 3.0 at y = 2.2.
    dirs = lidar()
    ranges = cast(START, dirs)
    r = int(np.argmax(dirs @ np.array([1.0, 0.0, 0.0])))
    end = START + ranges[r] * dirs[r]
    assert 2.99 < end[0] < 3.01
    assert vm.label_at(end) == OCCUPIED  # the voxel the return lies in
    assert vm.label_at(START + 0.5 * ranges[r] * dirs[r]) == FREE
    assert vm.label_at(end + 0.6 * dirs[r]) == UNKNOWN  # inside and behind the pillar: never seen
    # Distance from O: ~0.1 m in front of the face, negative inside (O), the full clamp in the open.
    assert vm.distance([2.9, 2.2, 1.5]) == pytest.approx(0.1, abs=0.03)
    assert vm.distance([3.2, 2.2, 1.5]) < 0.0
    assert vm.distance([3.9, 2.2, 1.5]) < 0.0  # the shadow behind the pillar is O
    assert vm.distance([2.0, 2.2, 1.5]) == pytest.approx(vm.max_distance - vm.resolution / 2)


def test_start_bubble_is_known_free_and_unseen_space_is_o():
    m = SensedMap(start_bubble=0.6)
    m.reset(START, {**reading(START), "ranges": np.full(len(lidar()), np.nan)})  # every ray dropped out
    vm = m.map
    assert vm.label_at(START) == FREE
    assert vm.label_at(START + [0.5, 0.0, 0.0]) == FREE
    assert vm.label_at(START + [0.7, 0.0, 0.0]) == UNKNOWN
    assert vm.distance(START) > 0.45
    assert vm.distance(START + [1.0, 0.0, 0.0]) < 0.0


def test_max_range_return_marks_free_up_to_max_range_and_nan_is_skipped():
    vm = VoxelMap(START, fill=0.0)
    d = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    vm.integrate(START, d, np.array([2.0, np.nan]), 2.0)  # range == max_range: no return
    assert vm.label_at(START + [1.9, 0.0, 0.0]) == FREE
    assert vm.label_at(START + [2.1, 0.0, 0.0]) == UNKNOWN
    assert vm.label_at(START + [0.0, 1.0, 0.0]) == UNKNOWN  # the NaN ray: no information


def test_occupied_evidence_wins_within_a_frame_and_log_odds_clamp():
    vm = VoxelMap(START, fill=0.0, clamp_high=2.0)
    d = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    for _ in range(5):
        vm.integrate(START, d, np.array([1.0, 3.0]), 5.0)  # the second ray crosses the first one's endpoint
    i, j, k = vm.index(START + [1.0, 0.0, 0.0])
    assert vm.logodds[i, j, k] == pytest.approx(2.0)  # 5 hits (0.85 each) clamped at 2
    assert vm.label_at(START + [1.0, 0.0, 0.0]) == OCCUPIED


@pytest.mark.parametrize("sticky", [True, False])
def test_a_return_inside_a_voxel_is_not_cleared_by_rays_passing_beside_it(sticky):
    """A thin pole fills a small part of its voxel: one frame's ray ends on it, later frames' rays pass it
    inside the same voxel.  With sticky hits (the default) the voxel stays occupied; plain log-odds free it."""
    vm = VoxelMap(START, fill=0.0, sticky_hits=sticky)
    pole = START + [1.0, 0.0, 0.0]
    i, j, k = vm.index(pole)
    inside = vm.corner + (np.array([i, j, k]) + [0.5, 0.8, 0.5]) * vm.resolution  # same voxel, 1.5 cm aside
    vm.integrate(START, np.array([[1.0, 0.0, 0.0]]), np.array([np.linalg.norm(pole - START)]), 5.0)
    assert vm.label_at(pole) == OCCUPIED
    beside = (inside - START) / np.linalg.norm(inside - START)
    for _ in range(6):
        vm.integrate(START, beside[None, :], np.array([3.0]), 5.0)  # passes through the voxel, ends beyond
    assert vm.label_at(pole) == (OCCUPIED if sticky else FREE)
    assert vm.label_at(START + 2.0 * beside) == FREE  # the passing ray still carves free space beyond


def test_the_declared_range_noise_keeps_free_space_three_sigma_short_of_returns_and_of_max_range():
    """noise_std 0.2 m: a return at 2 m frees up to 1.4 m (not 1.95 m), a ray without one up to 4.4 m of 5."""
    d = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    labels = {}
    for noise in (0.0, 0.2):
        m = SensedMap(fill=0.0, start_bubble=0.1)
        frame = {"origin": START, "directions": d, "ranges": np.array([2.0, 5.0]), "max_range": 5.0}
        m.reset(START, {**frame, "noise_std": noise})
        labels[noise] = [m.map.label_at(START + [x, 0.0, 0.0]) for x in (1.3, 1.5, 1.9)]
        labels[noise] += [m.map.label_at(START + [0.0, y, 0.0]) for y in (4.3, 4.7)]
    assert labels[0.0] == [FREE, FREE, FREE, FREE, FREE]
    assert labels[0.2] == [FREE, UNKNOWN, UNKNOWN, FREE, UNKNOWN]
    for bad in (-0.1, float("nan"), "loud"):
        with pytest.raises(ValueError, match="noise_std"):
            SensedMap().reset(START, {**reading(START), "noise_std": bad})


def test_first_hit_of_a_head_on_path_gives_the_faces_normal_and_offset(sensed):
    geom = sensed.geometry
    path = np.linspace(START, [2.9, 2.2, 1.5], 63)
    k, s, j = geom.first_hit(path, 0.35)
    p = path[k] + s * (path[k + 1] - path[k])
    assert p[0] == pytest.approx(3.0 - 0.35, abs=0.02)  # the face at 3.0 grown by the inflation
    np.testing.assert_allclose(geom.normals[j], [-1.0, 0.0, 0.0], atol=1e-6)
    assert geom.offsets[j] == pytest.approx(geom.normals[j] @ p, abs=1e-6)
    assert not geom.enclosure[j]
    # A path that stays in the open is free; its clearance is positive and below the clamp.
    free = np.linspace(START, START + [0.8, 0.0, 0.0], 63)
    assert geom.first_hit(free, 0.35)[2] == -1
    assert 0.35 < geom.clearance(free) <= sensed.map.max_distance


def test_start_inside_the_layer_hits_at_zero_only_when_going_deeper(sensed):
    geom = sensed.geometry
    start = np.array([2.8, 2.2, 1.5])  # 0.2 m from the face: inside a 0.35 m layer
    deeper = np.linspace(start, start + [0.1, 0.0, 0.0], 20)
    k, s, j = geom.first_hit(deeper, 0.35)
    assert (k, s) == (0, 0.0)
    depth = geom.offsets[j] - geom.normals[j] @ start
    assert depth == pytest.approx(0.35 - sensed.map.distance(start), abs=1e-6)
    away = np.linspace(start, start - [0.3, 0.0, 0.0], 20)
    assert geom.first_hit(away, 0.35)[2] == -1
    assert geom.first_hit(away, 0.35, -np.inf)[2] >= 0  # with -inf any start inside counts


def test_same_readings_give_the_same_map_bit_for_bit():
    def build():
        m = SensedMap()
        m.reset(START, reading(START))
        for x in (1.1, 1.2, 1.3):
            m.update(reading(START + [x - 1.0, 0.0, 0.0]))
        return m.map

    a, b = build(), build()
    assert np.array_equal(a.logodds, b.logodds)
    assert np.array_equal(a.known_free(), b.known_free())
    box = (slice(90, 150), slice(90, 150), slice(40, 80))
    lo, hi = (90, 90, 40), (150, 150, 80)
    assert np.array_equal(a.field(lo, hi), b.field(lo, hi))
    assert a.field(lo, hi).shape == a.logodds[box].shape


def test_distances_are_the_exact_clamped_transform_of_the_closed_free_space():
    """The lazily searched voxel distances equal a brute-force Euclidean transform of the non-free voxels."""
    from scipy import ndimage

    m = SensedMap()
    m.reset(START, reading(START))
    m.update(reading(START + [0.3, 0.2, 0.0]))
    vm = m.map
    free = vm.known_free()
    reference = np.minimum(ndimage.distance_transform_edt(free) * vm.resolution, vm.max_distance)
    lo, hi = np.array([60, 60, 30]), np.array([180, 180, 90])
    box = tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))
    assert free[box].any() and not free[box].all()
    assert np.allclose(vm.field(lo, hi), reference[box], atol=1e-12, rtol=0)


@pytest.mark.parametrize("fill", [0.0, 0.15])
def test_cached_distances_stay_exact_across_frames_that_change_the_map(fill):
    """Distances queried before each frame (so cached) and again after it equal the exact transform of the new
    known free space: a refresh marks stale every cached distance a flipped voxel can alter.  The frames move
    the sensor, add range noise, and put a new box where the cached distances were small (free -> occupied)."""
    from scipy import ndimage

    rng = np.random.default_rng(7)
    m = SensedMap(fill=fill)
    m.reset(START, reading(START))
    vm = m.map
    lo, hi = np.array([90, 80, 40]), np.array([150, 130, 80])
    box = tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))
    appeared = (np.array([1.5, 2.0, 1.2]), np.array([1.6, 2.5, 1.8]))
    refreshes = vm.refreshes
    for step, x in enumerate((0.0, 0.05, 0.1, 0.15, 0.2, 0.25)):
        vm.field(lo, hi)  # fill the cache with the current map's distances
        origin = START + [x, 0.02 * step, 0.0]
        frame = reading(origin, boxes=(PILLAR, appeared) if step >= 3 else (PILLAR,))
        frame["ranges"] = frame["ranges"] + rng.normal(0.0, 0.02, frame["ranges"].shape)
        m.update(frame)
        reference = np.minimum(ndimage.distance_transform_edt(vm.known_free()) * vm.resolution, vm.max_distance)
        assert np.allclose(vm.field(lo, hi), reference[box], atol=1e-12, rtol=0), f"frame {step}"
    assert vm.refreshes - refreshes == 6, "every frame changed the map"


def test_the_known_free_space_is_the_closing_of_the_observed_free_space_minus_occupied():
    from scipy import ndimage

    m = SensedMap()
    m.reset(START, reading(START))
    vm = m.map
    observed = vm.logodds < 0
    size = 2 * int(round(vm.fill / vm.resolution)) + 1
    closing = ndimage.binary_erosion(
        ndimage.binary_dilation(observed, np.ones((size,) * 3)), np.ones((size,) * 3), border_value=1
    )
    expected = observed | (closing & (vm.logodds <= 0))
    for axis in range(3):  # the grid's outer layer is never free
        expected[(slice(None),) * axis + (0,)] = False
        expected[(slice(None),) * axis + (-1,)] = False
    assert np.array_equal(vm.known_free(), expected)


def test_a_stale_frame_changes_nothing(sensed):
    before = sensed.map.logodds.copy()
    assert sensed.update(reading(START + [0.3, 0.0, 0.0], fresh=False)) is False
    assert np.array_equal(before, sensed.map.logodds)


def test_the_closing_fills_gaps_between_rays_but_not_the_shadow():
    sparse = SensedMap(fill=0.0)
    closed = SensedMap()
    for m in (sparse, closed):
        m.reset(START, reading(START))
    p = [2.4, 2.5, 1.2]  # between rays 1.4 m away
    assert sparse.map.distance(p) < 0.2 < closed.map.distance(p)
    assert closed.map.distance([3.9, 2.2, 1.5]) < 0.0


def test_bad_readings_and_options_name_the_field():
    with pytest.raises(ValueError, match="lacks ranges"):
        check_reading({"origin": START, "directions": lidar(), "max_range": 5.0})
    with pytest.raises(ValueError, match="directions must be"):
        check_reading({"origin": START, "directions": lidar()[:, :2], "ranges": np.ones(512), "max_range": 5.0})
    with pytest.raises(ValueError, match="max_range"):
        check_reading({**reading(START), "max_range": 0.0})
    with pytest.raises(ValueError, match="resolution"):
        VoxelMap(START, resolution=0.0)
    with pytest.raises(ValueError, match="extent"):
        VoxelMap(START, extent=(1.0, -1.0, 1.0))
    with pytest.raises(ValueError, match="start_bubble"):
        SensedMap(start_bubble=-1.0)
    with pytest.raises(ValueError, match="fill"):
        SensedMap(fill=-0.1)
    with pytest.raises(TypeError, match="sticky_hits"):
        VoxelMap(START, sticky_hits="yes")
    with pytest.raises(ValueError, match="noise_std"):
        VoxelMap(START).integrate(START, lidar(), np.ones(512), 5.0, noise_std=-0.1)
    m = SensedMap(extent=(2.0, 2.0, 2.0))
    m.reset(START, reading(START))
    with pytest.raises(ValueError, match="outside the map"):
        m.update(reading(START + [1.5, 0.0, 0.0]))


def test_geometry_hit_records_are_a_ring(sensed):
    geom = MapGeometry(sensed.map)
    path = np.linspace(START, [2.9, 2.2, 1.5], 63)
    js = [geom.first_hit(path, 0.35)[2] for _ in range(len(geom) + 1)]
    assert js[0] == 0 and js[-1] == 0 and len(set(js)) == len(geom)
