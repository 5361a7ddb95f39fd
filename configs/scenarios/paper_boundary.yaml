# The paper's first setting: an empty room; only walls, floor and ceiling to avoid.
description: empty 6 x 5 x 3 m room (walls, floor, ceiling only)
room:
  size: [6.0, 5.0, 3.0]
  obstacles: []
vehicle: ardrone2
start_region: {low: [1.5, 1.5, 1.0], high: [4.5, 3.5, 2.0]}
min_goal_distance: 1.5
