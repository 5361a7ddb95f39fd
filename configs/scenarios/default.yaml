# Goal reaching in a 6 x 5 x 3 m room with three obstacles (a pillar, a low crate, a box hanging from the ceiling).
# Starts and goals: anywhere in the free space.  Lengths in m, yaw in rad.
description: goal reaching in a 6 x 5 x 3 m room with a pillar, a crate and a hanging box
room:
  size: [6.0, 5.0, 3.0]
  obstacles:
    - {center: [2.0, 1.5, 1.5], half_extents: [0.25, 0.25, 1.5], yaw: 0.0}
    - {center: [4.0, 3.5, 0.4], half_extents: [0.6, 0.4, 0.4], yaw: 0.5}
    - {center: [3.6, 1.4, 2.5], half_extents: [0.4, 0.4, 0.5], yaw: 0.0}
vehicle: ardrone2
min_goal_distance: 1.5
