# Concave pockets made of touching boxes: U shapes of three walls (some roofed: a cave open on one side)
# and stacks of 2-3 boxes that rest on each other shifted sideways, at any yaw, redrawn from the seed on
# every reset.  Flying into a pocket leaves one way out.
description: U-shaped pockets (some roofed) and stacked boxes, all of touching boxes, redrawn every reset
room:
  size: [8.0, 5.0, 3.0]
  obstacles: []
vehicle: ardrone2
start_region: {low: [0.5, 0.6, 0.6], high: [1.1, 4.4, 2.0]}
goal_region: {low: [6.9, 0.6, 0.6], high: [7.5, 4.4, 2.0]}
min_goal_distance: 5.5
random_structures:
  - kind: pocket
    count_min: 1
    count_max: 2
    area_low: [1.5, 0.0]
    area_high: [6.5, 5.0]
    opening_low: 0.9        # m, inner width
    opening_high: 1.3
    depth_low: 0.6
    depth_high: 1.1
    thickness: 0.1
    height_low: 1.2
    height_high: 2.2
    yaw_max: 3.141592653589793
  - kind: pocket
    roof: true
    count_min: 0
    count_max: 1
    area_low: [1.5, 0.0]
    area_high: [6.5, 5.0]
    opening_low: 0.9
    opening_high: 1.3
    depth_low: 0.6
    depth_high: 1.0
    thickness: 0.1
    height_low: 1.0
    height_high: 1.6
    yaw_max: 3.141592653589793
  - kind: stack
    count_min: 1
    count_max: 2
    area_low: [1.5, 0.0]
    area_high: [6.5, 5.0]
    levels_min: 2
    levels_max: 3
    half_low: [0.2, 0.2, 0.15]
    half_high: [0.45, 0.45, 0.4]
    offset_max: 0.25
    yaw_max: 3.141592653589793
structure_spacing: 0.7
