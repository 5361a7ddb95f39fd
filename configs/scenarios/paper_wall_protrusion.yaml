# A box protruding 1.2 m from the wall at x = 6; starts face it from the other side of the room.
description: a box protruding from the x = 6 m wall, flown at from x = 1-2 m
room:
  size: [6.0, 5.0, 3.0]
  obstacles:
    - {center: [5.4, 2.5, 1.5], half_extents: [0.6, 0.5, 0.5], yaw: 0.0}
vehicle: ardrone2
start_region: {low: [1.0, 2.2, 1.3], high: [2.0, 2.8, 1.7]}
goal_region: {low: [4.0, 0.5, 1.0], high: [5.4, 1.5, 2.0]}
min_goal_distance: 2.0
