# Boxes hanging from the ceiling with their underside 0.6-1.1 m above the floor (the gap below is close to
# the AR.Drone's 0.6 m diameter), redrawn from the seed on every reset.  Starts and goals lie low, at either
# end of the room, so the straight path runs under the overhangs; a climb there meets their undersides.
description: 2-4 low boxes hanging from the ceiling between low starts and goals, redrawn every reset
room:
  size: [8.0, 5.0, 3.0]
  obstacles: []
vehicle: ardrone2
start_region: {low: [0.5, 0.6, 0.5], high: [1.1, 4.4, 1.0]}
goal_region: {low: [6.9, 0.6, 0.5], high: [7.5, 4.4, 1.0]}
min_goal_distance: 5.5
random_structures:
  - kind: overhang
    count_min: 2
    count_max: 4
    area_low: [1.5, 0.0]
    area_high: [6.5, 5.0]
    half_low: [0.3, 0.3]
    half_high: [0.8, 0.7]
    gap_low: 0.6            # m, underside above the floor
    gap_high: 1.1
    yaw_max: 0.7853981633974483
structure_spacing: 0.6
