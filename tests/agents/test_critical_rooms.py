"""Shielded flights in rooms whose boxes stand at the critical distances (agents/critical_rooms.py)."""

import numpy as np
import pytest

from aca_gym.agents.critical_rooms import critical_gaps, critical_room, fly_critical, layer_start
from aca_gym.room import RoomConfig

#: The operators that fly into corners and along walls, where the room's margin layers meet.
CORNER_OPERATORS = ["reckless-corner", "reckless-wall", "reckless-floor", "reckless-ceiling", "reckless-oblique"]


def test_critical_rooms_are_valid_seeded_and_hold_the_critical_gaps():
    gaps = critical_gaps(0.3, 0.05)
    assert gaps == pytest.approx((0.7, 0.35, 0.0))
    a = critical_room(np.random.default_rng(3), 0.3, 0.05, 4)
    assert a == critical_room(np.random.default_rng(3), 0.3, 0.05, 4)
    room = RoomConfig.from_dict(a)  # validated: every box inside the room
    first = room.obstacles[0]
    low = np.array(first.center) - np.array(first.half_extents)
    assert any(np.isclose(low[0], g) for g in gaps)
    start = layer_start(np.random.default_rng(1), a, 0.3, 0.05)
    assert 0.0 < room.clearance(np.array(start), 0.3) < 0.05


@pytest.mark.slow
def test_corner_flights_in_critical_rooms_do_not_collide_shielded():
    """16 episodes of 5 s (AR.Drone, margin 0.05 m; 3 of 4 start inside a margin layer; no faults and the mild
    set's four corners in turn) and 16 of the Crazyflie at margin 0.1 m.  The code before the room was declared
    collided in 6 of 40 such AR.Drone episodes without faults (docs/history.md, issue 23)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    from reliability import mild_faults

    for vehicle, margin in (("ardrone2", 0.05), ("crazyflie", 0.1)):
        out = fly_critical(
            {
                "vehicle": vehicle,
                "margin": margin,
                "seed": 100,
                "episodes": 16,
                "seconds": 5.0,
                "operators": CORNER_OPERATORS,
                "faults": [{}] + [faults for _, faults in mild_faults(vehicle)[-4:]],
            }
        )
        assert out["shielded"]["collisions"] == 0, out["shielded"]["rooms"]
        assert out["shielded"]["min_clearance"] > 0.0
        assert out["unshielded"]["collisions"] >= 12  # the operators really fly into the surfaces
