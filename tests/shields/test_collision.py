"""First-hit search of a path against inflated facets: exact values, back faces, culling vs brute force."""

import numpy as np
import pytest

from aca_gym.room import RoomConfig
from aca_gym.shields.collision import FacetSet, closest_point_on_triangle


def _brute_force_first_hit(path, facets, planes_only=0):
    """Reference without culling: every segment against every facet (Moller-Trumbore, front faces only);
    the first ``planes_only`` facets (the room, a convex enclosure) count as their whole planes."""
    v0, e1, e2 = facets[:, 0], facets[:, 1] - facets[:, 0], facets[:, 2] - facets[:, 0]
    n = np.cross(e1, e2)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    for k in range(len(path) - 1):
        a, d = path[k], path[k + 1] - path[k]
        ha = np.einsum("ij,ij->i", n, a - v0)
        hb = np.einsum("ij,ij->i", n, path[k + 1] - v0)
        pv = np.cross(d, e2)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / np.einsum("ij,ij->i", e1, pv)
            tv = a - v0
            beta = np.einsum("ij,ij->i", tv, pv) * inv
            qv = np.cross(tv, e1)
            gamma = (qv @ d) * inv
            s = np.einsum("ij,ij->i", e2, qv) * inv
        inside = (beta >= -1e-7) & (gamma >= -1e-7) & (beta + gamma <= 1 + 1e-7)
        inside[:planes_only] = True
        ok = (ha >= 0) & (hb < 0) & inside
        if ok.any():
            j = int(np.flatnonzero(ok)[np.argmin(s[ok])])
            return k, float(s[j]), j
    return -1, 0.0, -1


def _room_with_boxes(rng, n_boxes):
    obstacles = []
    for _ in range(n_boxes):
        half = rng.uniform(0.1, 0.6, 3)
        reach = np.linalg.norm(half[:2]) * np.ones(3)
        reach[2] = half[2]
        center = rng.uniform(reach + 0.01, np.array([8, 8, 4]) - reach - 0.01)
        obstacles.append({"center": center.tolist(), "half_extents": half.tolist(), "yaw": float(rng.uniform(-1, 1))})
    return RoomConfig.from_dict({"size": [8, 8, 4], "obstacles": obstacles})


def test_straight_path_into_a_wall_hits_it_at_the_right_point():
    room = RoomConfig.from_dict({"size": [6, 5, 3]})
    facets = FacetSet(room.facets(0.3), enclosure_facets=room.enclosure_facets)
    path = np.array([[3.0, 2.5, 1.5], [5.0, 2.5, 1.5], [6.5, 2.5, 1.5]])
    k, s, j = facets.first_hit(path)
    assert k == 1 and np.isclose(s, (5.7 - 5.0) / 1.5)
    np.testing.assert_allclose(facets.normals[j], [-1, 0, 0])
    assert np.isclose(facets.offsets[j], -5.7)


def test_back_faces_and_near_misses_are_not_hits():
    room = RoomConfig.from_dict(
        {"size": [6, 5, 3], "obstacles": [{"center": [3, 2.5, 1], "half_extents": [0.5, 0.5, 0.5]}]}
    )
    facets = FacetSet(room.facets(0.3), enclosure_facets=room.enclosure_facets)
    # Passes just above the inflated box (top at 1.8): no hit.
    assert facets.first_hit(np.array([[1.0, 2.5, 1.81], [5.0, 2.5, 1.81]]))[2] == -1
    # Leaves the box through its far side (behind its faces): the exit face is a back face.
    assert facets.first_hit(np.array([[3.0, 2.5, 1.0], [3.0, 2.5, 1.5]]))[2] == -1
    # Through the box: hit on the near (-x) face.
    k, s, j = facets.first_hit(np.array([[1.0, 2.5, 1.0], [5.0, 2.5, 1.0]]))
    np.testing.assert_allclose(facets.normals[j], [-1, 0, 0])
    assert np.isclose(1.0 + s * 4.0, 3 - 0.8)


def test_start_inside_the_inflation_layer_is_a_hit_only_when_going_deeper():
    room = RoomConfig.from_dict({"size": [6, 5, 3]})
    facets = FacetSet(room.facets(0.3), enclosure_facets=room.enclosure_facets)
    inside = np.array([[5.75, 2.5, 1.5], [5.8, 2.5, 1.5]])  # 5 cm into the layer, moving on toward the wall
    assert facets.first_hit(inside, inside_depth=0.3)[:2] == (0, 0.0)
    leaving = np.array([[5.75, 2.5, 1.5], [5.6, 2.5, 1.5]])
    assert facets.first_hit(leaving, inside_depth=0.3)[2] == -1
    assert facets.first_hit(inside, inside_depth=0.0)[2] == -1  # the option off: blind


def test_room_corner_layer_is_seen_though_no_face_lies_under_the_start():
    """Just inside the layer in a room corner, the start projects outside every (shrunk) wall triangle;
    the room is an enclosure (free space = intersection of halfspaces), so it still counts."""
    room = RoomConfig.from_dict(
        {"size": [6, 5, 3], "obstacles": [{"center": [3, 2.5, 1], "half_extents": [0.5, 0.5, 0.5]}]}
    )
    facets = FacetSet(room.facets(0.35), enclosure_facets=room.enclosure_facets)
    assert facets.enclosure[:12].all() and not facets.enclosure[12:].any()
    corner = np.array([[5.652, 4.652, 0.338], [5.66, 4.66, 0.32]])
    assert facets.first_hit(corner, inside_depth=0.35)[2] >= 0
    # Beside a solid box, behind the plane of one face but not over it: not inside (no false alarm).
    beside = np.array([[2.2, 1.6, 1.0], [2.25, 1.6, 1.0]])  # behind the -x face's plane, off its extent
    assert facets.first_hit(beside, inside_depth=0.35)[2] == -1


def test_culled_search_equals_brute_force_on_random_paths_and_rooms():
    rng = np.random.default_rng(5)
    hits = 0
    for trial in range(150):
        room = _room_with_boxes(rng, int(rng.integers(0, 8)))
        tri = room.facets(0.2)
        facets = FacetSet(tri, enclosure_facets=room.enclosure_facets)
        start = rng.uniform([0.5, 0.5, 0.5], [7.5, 7.5, 3.5])
        steps = np.cumsum(rng.normal(size=(30, 3)) * 0.15 + rng.normal(size=3) * 0.1, axis=0)
        path = np.vstack([start, start + steps])
        got = facets.first_hit(path)
        want = _brute_force_first_hit(path, tri, planes_only=12)
        # Same segment and the same surface (the room's two triangles of a wall share its plane).
        assert got[0] == want[0] and (
            got[2] == want[2]
            or (got[2] < 12 and want[2] < 12 and np.allclose(facets.normals[got[2]], facets.normals[want[2]]))
        ), trial
        if want[2] >= 0:
            assert np.isclose(got[1], want[1], atol=1e-9)
            hits += 1
    assert 30 <= hits <= 140  # both outcomes exercised


def test_path_clearance_equals_the_exact_signed_distance_on_random_rooms():
    """150 random rooms of up to 7 yawed (and possibly overlapping) boxes, 40 points each: the shield's
    path clearance (which ranks the fallback's candidates) is the exact signed distance of RoomConfig,
    inside boxes included, and a path's clearance is the least over its points."""
    rng = np.random.default_rng(11)
    inside = 0
    for trial in range(150):
        room = _room_with_boxes(rng, int(rng.integers(1, 8)))
        facets = FacetSet(room.facets(0.2), room.facets(0.0), room.enclosure_facets)
        points = rng.uniform([0.05, 0.05, 0.05], [7.95, 7.95, 3.95], size=(40, 3))
        exact = np.array([room.signed_distance(p) for p in points])
        got = np.array([facets.clearance(p[None], reach=20.0) for p in points])
        np.testing.assert_allclose(got, exact, atol=1e-9, err_msg=f"room {trial}")
        assert facets.clearance(points, reach=20.0) == pytest.approx(exact.min(), abs=1e-9)
        inside += int(np.sum(exact < 0))
    assert inside >= 20  # points inside boxes exercised (28 with this seed)


def test_path_clearance_in_front_of_a_box_is_positive():
    """A point 0.5 m in front of a box lies behind the plane of the box's far face; the old clearance took
    that face's sign and reported -1.3 m, which made the fallback rank braking candidates at random."""
    room = RoomConfig.from_dict(
        {"size": [6, 5, 3], "obstacles": [{"center": [3.6, 1.4, 2.5], "half_extents": [0.4, 0.4, 0.5], "yaw": 0.0}]}
    )
    facets = FacetSet(room.facets(0.35), room.facets(0.0), room.enclosure_facets)
    path = np.array([[4.5, 1.4, 2.5], [4.3, 1.4, 2.0], [4.1, 1.4, 1.8]])
    assert facets.clearance(path) == pytest.approx(min(room.signed_distance(p) for p in path), abs=1e-12)
    assert facets.clearance(path) > 0.1


def test_path_clearance_of_touching_boxes_equals_the_exact_signed_distance():
    """Boxes that share vertices (stacked with equal footprints, side by side) form one connected component
    whose coincident faces point opposite ways, so the nearest facets disagree at the seams; 3,000 points
    (2,000 within 5 cm of a seam) match RoomConfig.signed_distance."""
    room = RoomConfig.from_dict(
        {
            "size": [6, 5, 3],
            "obstacles": [
                {"center": [3.0, 2.5, 0.5], "half_extents": [0.5, 0.5, 0.5]},
                {"center": [3.0, 2.5, 1.5], "half_extents": [0.5, 0.5, 0.5]},  # on top of the first
                {"center": [2.0, 2.5, 0.5], "half_extents": [0.5, 0.5, 0.5]},
            ],
        }
    )  # beside the first
    facets = FacetSet(room.facets(0.2), room.facets(0.0), room.enclosure_facets)
    assert facets.component_start.size - 1 == 2  # the room, and the three boxes as one component
    rng = np.random.default_rng(3)
    anywhere = rng.uniform([1.2, 1.7, 0.05], [3.8, 3.3, 2.3], size=(1000, 3))
    stacked_seam = rng.uniform([2.4, 1.9, 0.95], [3.6, 3.1, 1.05], size=(1000, 3))  # around z = 1
    side_seam = rng.uniform([2.45, 1.9, 0.05], [2.55, 3.1, 1.1], size=(1000, 3))  # around x = 2.5
    points = np.vstack([anywhere, stacked_seam, side_seam])
    exact = np.array([room.signed_distance(p) for p in points])
    got = np.array([facets.clearance(p[None]) for p in points])
    np.testing.assert_allclose(got, np.minimum(exact, 1.0), atol=1e-9)
    assert np.sum(exact < 0) >= 500


def test_closest_point_on_triangle_is_the_nearest_point_in_every_voronoi_region():
    """Points around random triangles (vertex, edge and face regions, both sides): the returned point lies in
    the triangle and no point of a fine barycentric grid of it is nearer."""
    rng = np.random.default_rng(7)
    grid = np.linspace(0.0, 1.0, 81)
    beta, gamma = np.meshgrid(grid, grid)
    keep = beta + gamma <= 1.0
    beta, gamma = beta[keep], gamma[keep]
    for _ in range(200):
        a, b, c = rng.normal(size=(3, 3))
        p = (a + b + c) / 3.0 + rng.normal(size=3) * 1.5
        q = closest_point_on_triangle(p, a, b - a, c - a)
        samples = a + beta[:, None] * (b - a) + gamma[:, None] * (c - a)
        d_grid = np.min(np.linalg.norm(samples - p, axis=1))
        d = np.linalg.norm(q - p)
        assert d <= d_grid + 1e-12
        # q lies in the triangle: its barycentric coordinates are in [0, 1] and sum to at most 1.
        coords = np.linalg.lstsq(np.stack([b - a, c - a], axis=1), q - a, rcond=None)[0]
        assert np.all(coords >= -1e-9) and coords.sum() <= 1.0 + 1e-9
        assert np.linalg.norm(a + np.stack([b - a, c - a], axis=1) @ coords - q) < 1e-9
