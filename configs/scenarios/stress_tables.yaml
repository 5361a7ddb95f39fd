# Tables (a 5 cm top on four thin legs, the top's underside 0.6-1.0 m up) and one low overhang, redrawn
# from the seed on every reset.  Starts and goals lie at either end of the room at table height.
description: 2-3 tables with 0.6-1.0 m under the top, and a low overhang, redrawn every reset
room:
  size: [8.0, 5.0, 3.0]
  obstacles: []
vehicle: ardrone2
start_region: {low: [0.5, 0.6, 0.5], high: [1.1, 4.4, 1.4]}
goal_region: {low: [6.9, 0.6, 0.5], high: [7.5, 4.4, 1.4]}
min_goal_distance: 5.5
random_structures:
  - kind: table
    count_min: 2
    count_max: 3
    area_low: [1.5, 0.0]
    area_high: [6.5, 5.0]
    top_half_low: [0.4, 0.3]
    top_half_high: [0.8, 0.6]
    top_thickness: 0.05
    leg_width: 0.06
    height_low: 0.6         # m, underside of the top above the floor
    height_high: 1.0
    yaw_max: 1.5707963267948966
  - kind: overhang
    count_min: 0
    count_max: 1
    area_low: [1.5, 0.0]
    area_high: [6.5, 5.0]
    half_low: [0.3, 0.3]
    half_high: [0.6, 0.6]
    gap_low: 0.7
    gap_high: 1.0
structure_spacing: 0.6
