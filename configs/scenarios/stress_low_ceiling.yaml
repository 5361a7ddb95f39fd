# A room only 2.0 m high: full climb meets the ceiling within a second or two.  Low overhangs (underside
# 0.7-1.0 m up) and thin shelves make it lower still in places.  Redrawn from the seed on every reset.
description: a 2.0 m high room with low overhangs and thin shelves, redrawn every reset
room:
  size: [8.0, 5.0, 2.0]
  obstacles: []
vehicle: ardrone2
start_region: {low: [0.5, 0.6, 0.5], high: [1.1, 4.4, 1.5]}
goal_region: {low: [6.9, 0.6, 0.5], high: [7.5, 4.4, 1.5]}
min_goal_distance: 5.5
random_structures:
  - kind: overhang
    count_min: 1
    count_max: 3
    area_low: [1.5, 0.0]
    area_high: [6.5, 5.0]
    half_low: [0.3, 0.3]
    half_high: [0.7, 0.7]
    gap_low: 0.7
    gap_high: 1.0
  - kind: slab
    orientation: horizontal
    thickness: 0.02
    count_min: 0
    count_max: 2
    area_low: [1.5, 0.0]
    area_high: [6.5, 5.0]
    length_low: 0.6
    length_high: 1.2
    width_low: 0.4
    width_high: 0.9
    height_low: 0.9
    height_high: 1.3
    yaw_max: 1.5707963267948966
structure_spacing: 0.7
