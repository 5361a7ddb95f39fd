# A floor-to-ceiling pillar turned by 45 deg so that a vertical edge points at the start region (-x).
description: a pillar's vertical edge flown at head-on along +x
room:
  size: [6.0, 5.0, 3.0]
  obstacles:
    - {center: [3.5, 2.5, 1.5], half_extents: [0.4, 0.4, 1.5], yaw: 0.7853981633974483}
vehicle: ardrone2
start_region: {low: [0.8, 2.3, 1.2], high: [1.2, 2.7, 1.8]}
goal_region: {low: [5.0, 2.0, 1.2], high: [5.5, 3.0, 1.8]}
min_goal_distance: 3.0
