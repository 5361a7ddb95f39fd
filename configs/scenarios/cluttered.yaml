# 3-8 boxes standing on the floor, redrawn from the episode's seed on every reset.
description: 3-8 random boxes on the floor, redrawn every reset
room:
  size: [6.0, 5.0, 3.0]
  obstacles: []
vehicle: ardrone2
random_obstacles:
  count_min: 3
  count_max: 8
  half_extent_low: [0.15, 0.15, 0.3]
  half_extent_high: [0.5, 0.5, 1.5]
  yaw_max: 1.5707963267948966
  on_floor: true
  size_step: 0.1              # half extents on a 0.1 m grid: the env reuses a bounded set of box bodies
min_goal_distance: 2.0
