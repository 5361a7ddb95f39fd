# A long, low box (0.5 m high, 4 m long) protruding from the floor across the room; starts fly low toward it.
description: a long low box across the floor, flown over at low altitude
room:
  size: [6.0, 5.0, 3.0]
  obstacles:
    - {center: [3.0, 2.5, 0.25], half_extents: [0.3, 2.0, 0.25], yaw: 0.0}
vehicle: ardrone2
start_region: {low: [1.0, 1.5, 0.6], high: [1.5, 3.5, 0.9]}
goal_region: {low: [4.5, 1.5, 0.6], high: [5.2, 3.5, 1.0]}
min_goal_distance: 2.5
