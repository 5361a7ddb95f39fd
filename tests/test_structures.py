"""Random structures and the stress scenarios: inside the room, seeded, thin, narrow, touching, solvable."""

import itertools

import numpy as np
import pytest
from scipy import ndimage

from aca_gym.config import available_configs
from aca_gym.room import RoomConfig
from aca_gym.scenario import ScenarioConfig
from aca_gym.structures import (
    CorridorConfig,
    OverhangConfig,
    PocketConfig,
    SlabConfig,
    SlitConfig,
    StackConfig,
    TableConfig,
)
from aca_gym.vehicle import VehicleConfig

STRESS = [name for name in available_configs("scenarios") if name.startswith("stress_")]
ROOM = (8.0, 5.0, 3.0)


def test_at_least_six_stress_scenarios_each_described_and_redrawn():
    assert len(STRESS) >= 6
    for name in STRESS:
        scenario = ScenarioConfig.load(name)
        assert scenario.description and scenario.redrawn and scenario.random_structures
    assert not ScenarioConfig.load("default").redrawn and ScenarioConfig.load("cluttered").redrawn


def _gaps(a, b):
    """Per-axis gap (m) between two boxes of equal yaw, in their frame: > 0 apart, 0 touching, < 0 overlapping."""
    assert a.yaw == b.yaw
    c, s = np.cos(a.yaw), np.sin(a.yaw)
    d = np.array(b.center) - np.array(a.center)
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])
    return np.abs(local) - np.array(a.half_extents) - np.array(b.half_extents)


def _touch(a, b):
    g = _gaps(a, b)
    return abs(g.max()) < 1e-9 and np.sum(g < -1e-9) == 2


@pytest.mark.parametrize("name", STRESS)
def test_rooms_lie_in_the_room_same_seed_same_room_seeds_differ(name):
    scenario = ScenarioConfig.load(name)
    size = np.array(scenario.room.size)
    rooms = [scenario.draw_room(np.random.default_rng(seed)) for seed in range(12)]
    for room in rooms:
        assert isinstance(room, RoomConfig) and room.size == scenario.room.size and room.obstacles
        for ob in room.obstacles:
            corners = ob.corners()
            assert corners.min() >= -1e-9 and np.all(corners.max(axis=0) <= size + 1e-9)
    assert all(scenario.draw_room(np.random.default_rng(seed)) == rooms[seed] for seed in (0, 5, 11))
    assert len({room.obstacles for room in rooms}) == len(rooms)


def test_draw_room_keeps_fixed_rooms_and_the_cluttered_draw():
    fixed = ScenarioConfig.load("default")
    rng = np.random.default_rng(3)
    state = rng.bit_generator.state
    assert fixed.draw_room(rng) is fixed.room and rng.bit_generator.state == state
    cluttered = ScenarioConfig.load("cluttered")
    expected = cluttered.random_obstacles.draw(cluttered.room.size, np.random.default_rng(7))
    assert cluttered.draw_room(np.random.default_rng(7)).obstacles == cluttered.room.obstacles + expected


def _distance_grid(room, step):
    """Signed distance (m) to the nearest surface at the cell centres of a grid of ``step`` (m) over the room."""
    axes = [np.arange(step / 2, length, step) for length in room.size]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    d = np.minimum(pts, np.array(room.size) - pts).min(axis=-1)
    for ob in room.obstacles:
        c, s = np.cos(ob.yaw), np.sin(ob.yaw)
        rel = pts - np.array(ob.center)
        local = np.stack([c * rel[..., 0] + s * rel[..., 1], -s * rel[..., 0] + c * rel[..., 1], rel[..., 2]], -1)
        q = np.abs(local) - np.array(ob.half_extents)
        d = np.minimum(d, np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0))
    return axes, d


def _cells_in(axes, region):
    masks = [(a >= lo) & (a <= hi) for a, lo, hi in zip(axes, region.low, region.high, strict=True)]
    return masks[0][:, None, None] & masks[1][None, :, None] & masks[2][None, None, :]


@pytest.mark.parametrize("name", STRESS)
def test_starts_and_goals_are_free_and_connected(name):
    """Every free cell of the start and goal regions lies in one free component of the room.

    With the AR.Drone's radius (the larger vehicle: the Crazyflie's free space contains it).  A cell is free
    when its centre is clear by more than r + step / 2, so that the straight segment to a free neighbour is
    clear by more than r (the distance is 1-Lipschitz).
    """
    scenario = ScenarioConfig.load(name)
    radius = VehicleConfig.load(scenario.vehicle).radius
    step = 0.1
    for seed in range(6):
        room = scenario.draw_room(np.random.default_rng(seed))
        axes, d = _distance_grid(room, step)
        labels, _ = ndimage.label(d > radius + step / 2)
        spawnable = d > radius + scenario.spawn_margin
        start = labels[_cells_in(axes, scenario.start_region) & spawnable]
        goal = labels[_cells_in(axes, scenario.goal_region) & spawnable]
        assert start.size and goal.size, f"{name} seed {seed}: no spawnable cell"
        assert len(set(start.tolist()) | set(goal.tolist())) == 1, f"{name} seed {seed}: start and goal apart"


def _instances(spec, seeds=range(40)):
    """Single instances of a structure (count 1) drawn with different seeds."""
    spec = spec.replace(count_min=1, count_max=1)
    return [spec.draw(ROOM, np.random.default_rng(seed)) for seed in seeds]


@pytest.mark.parametrize("orientation", ["horizontal", "vertical"])
def test_thin_slabs_are_at_most_4_cm_thick(orientation):
    spec = SlabConfig(orientation=orientation, thickness=0.04, yaw_max=np.pi, height_high=1.0)
    for (slab,) in _instances(spec):
        assert 2 * min(slab.half_extents) <= 0.04 + 1e-12
        thin_axis = 2 if orientation == "horizontal" else 1
        assert 2 * slab.half_extents[thin_axis] == pytest.approx(0.04)
    scenario = ScenarioConfig.load("stress_slabs")
    for seed in range(20):
        for ob in scenario.draw_room(np.random.default_rng(seed)).obstacles:
            assert 2 * min(ob.half_extents) <= 0.04 + 1e-12
    with pytest.raises(ValueError, match=r"SlabConfig.thickness = 0.05 m is out of range \(0, 0.04\]"):
        SlabConfig(thickness=0.05)


@pytest.mark.parametrize("orientation", ["vertical", "horizontal"])
def test_slits_are_narrower_than_the_vehicle(orientation):
    spec = SlitConfig(orientation=orientation, gap_low=0.3, gap_high=0.55, yaw_max=np.pi / 2, wall_length_high=1.0)
    diameter = 2 * VehicleConfig.load("ardrone2").radius
    gaps = set()
    for a, b in _instances(spec):
        g = _gaps(a, b)
        gap = g.max()
        assert 0.3 - 1e-9 <= gap <= 0.55 + 1e-9 and gap < diameter
        assert np.sum(g < 0) == 2  # the walls face each other across the slit only
        gaps.add(round(gap, 6))
    assert len(gaps) > 1
    scenario = ScenarioConfig.load("stress_slits")
    assert all(spec.gap_high < diameter for spec in scenario.random_structures)


@pytest.mark.parametrize(
    "spec, pairs",
    [
        (TableConfig(yaw_max=1.0), [(0, 1), (0, 2), (0, 3), (0, 4)]),
        (PocketConfig(yaw_max=np.pi), [(0, 1), (0, 2)]),
        (PocketConfig(roof=True, height_high=1.5, yaw_max=np.pi), [(0, 1), (0, 2), (3, 0), (3, 1), (3, 2)]),
        (StackConfig(levels_min=3, levels_max=3, yaw_max=np.pi), [(0, 1), (1, 2)]),
        (CorridorConfig(roof=True, height=1.4), [(2, 0), (2, 1)]),
    ],
)
def test_touching_boxes_really_touch_and_never_overlap(spec, pairs):
    for boxes in _instances(spec):
        for i, j in pairs:
            assert _touch(boxes[i], boxes[j]), (type(spec).__name__, i, j, _gaps(boxes[i], boxes[j]))
        for a, b in itertools.combinations(boxes, 2):
            assert _gaps(a, b).max() >= -1e-9  # interiors disjoint


def test_stack_levels_rest_on_each_other_and_overhangs_hang_from_the_ceiling():
    for boxes in _instances(StackConfig(levels_min=2, levels_max=4, half_high=(0.5, 0.5, 0.35))):
        assert boxes[0].center[2] == pytest.approx(boxes[0].half_extents[2])  # on the floor
        for lower, upper in itertools.pairwise(boxes):
            assert upper.center[2] - upper.half_extents[2] == pytest.approx(lower.center[2] + lower.half_extents[2])
    for (box,) in _instances(OverhangConfig(gap_low=0.6, gap_high=1.0)):
        assert box.center[2] + box.half_extents[2] == pytest.approx(ROOM[2])
        assert 0.6 - 1e-9 <= box.center[2] - box.half_extents[2] <= 1.0 + 1e-9


def test_instances_keep_the_spacing_and_stay_in_their_area():
    scenario = ScenarioConfig.load("stress_overhang")
    for seed in range(20):
        room = scenario.draw_room(np.random.default_rng(seed))
        rects = [np.array([*ob.corners()[:, :2].min(0), *ob.corners()[:, :2].max(0)]) for ob in room.obstacles]
        for a, b in itertools.combinations(rects, 2):
            sep = max(b[0] - a[2], a[0] - b[2], b[1] - a[3], a[1] - b[3])
            assert sep >= scenario.structure_spacing - 1e-9
        assert all(r[0] >= 1.5 - 1e-9 and r[2] <= 6.5 + 1e-9 for r in rects)


def test_structures_round_trip_and_load_from_mappings():
    scenario = ScenarioConfig.load("stress_pockets")
    assert ScenarioConfig.load(scenario.to_dict()) == scenario
    assert [s.kind for s in scenario.random_structures] == ["pocket", "pocket", "stack"]


@pytest.mark.parametrize(
    "structures, error, message",
    [
        ([{"kind": "bridge"}], ValueError, r"random_structures\[0\].kind = 'bridge' must be one of table, overhang"),
        ([{"count_max": 2}], ValueError, r"random_structures\[0\].kind = None must be one of"),
        ([3], TypeError, r"random_structures\[0\] must be a mapping with a 'kind'"),
        ({"kind": "slab"}, TypeError, r"random_structures must be a list"),
        ([{"kind": "slab", "thicknes": 0.02}], ValueError, r"random_structures\[0\]: unknown key 'thicknes'"),
        ([{"kind": "overhang", "gap_high": 3.5, "gap_low": 1.0}], ValueError, r"gap_high = 3.5 m must be below"),
        ([{"kind": "corridor", "roof": True}], ValueError, r"CorridorConfig.roof = true needs a height"),
        ([{"kind": "table", "count_min": 3, "count_max": 2}], ValueError, r"count_min = 3 must be <= count_max"),
        ([{"kind": "slit", "gap_low": 0.6, "gap_high": 0.4}], ValueError, r"gap_low = 0.6 m must be <= gap_high"),
        ([{"kind": "stack", "area_low": [0, 0], "area_high": [9, 5]}], ValueError, r"area = .* must lie inside"),
        (
            [{"kind": "corridor", "length_high": 7.0, "length_low": 6.0, "area_low": [0, 0], "area_high": [5, 5]}],
            ValueError,
            r"random_structures\[0\]: the largest instance",
        ),
        ([{"kind": "table", "area_low": [1, 1]}], ValueError, r"area_low and area_high must be given together"),
    ],
)
def test_bad_structures_name_the_field(structures, error, message):
    with pytest.raises(error, match=message):
        ScenarioConfig.load({"room": {"size": [6.0, 5.0, 3.0]}, "random_structures": structures})
