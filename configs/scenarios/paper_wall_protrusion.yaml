# The paper's third experiment (Fig. 6): flying along a wall out of which a box protrudes.
# The box sticks 1.2 m out of the x = 6 m wall at y = 2-3 m; starts and goals lie along that wall on
# either side of it; the straight path between them runs into the box in 2 of 3 episodes.
description: along the x = 6 m wall past a box protruding 1.2 m from it
room:
  size: [6.0, 5.0, 3.0]
  obstacles:
    - {center: [5.4, 2.5, 1.5], half_extents: [0.6, 0.5, 0.5], yaw: 0.0}
vehicle: ardrone2
start_region: {low: [4.2, 0.5, 1.2], high: [4.8, 1.0, 1.8]}
goal_region: {low: [4.2, 4.0, 1.2], high: [4.8, 4.5, 1.8]}
min_goal_distance: 3.0
