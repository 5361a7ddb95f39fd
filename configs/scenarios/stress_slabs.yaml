# Thin slabs, 2 and 4 cm thick: floating horizontal shelves and vertical panels at any yaw, redrawn from
# the seed on every reset.  The rays of the observation may pass between shelves; the shield's facets
# of a slab this thin lie close together.
description: floating thin shelves (2 and 4 cm) and thin vertical panels (2 cm), redrawn every reset
room:
  size: [8.0, 5.0, 3.0]
  obstacles: []
vehicle: ardrone2
start_region: {low: [0.5, 0.6, 0.6], high: [1.1, 4.4, 2.4]}
goal_region: {low: [6.9, 0.6, 0.6], high: [7.5, 4.4, 2.4]}
min_goal_distance: 5.5
random_structures:
  - kind: slab
    orientation: horizontal
    thickness: 0.02
    count_min: 1
    count_max: 2
    area_low: [1.5, 0.0]
    area_high: [6.5, 5.0]
    length_low: 0.6
    length_high: 1.4
    width_low: 0.4
    width_high: 1.0
    height_low: 0.7         # m, the slab's mid-plane
    height_high: 2.2
    yaw_max: 1.5707963267948966
  - kind: slab
    orientation: horizontal
    thickness: 0.04
    count_min: 1
    count_max: 2
    area_low: [1.5, 0.0]
    area_high: [6.5, 5.0]
    length_low: 0.6
    length_high: 1.4
    width_low: 0.4
    width_high: 1.0
    height_low: 0.7
    height_high: 2.2
  - kind: slab
    orientation: vertical
    thickness: 0.02
    count_min: 1
    count_max: 3
    area_low: [1.5, 0.0]
    area_high: [6.5, 5.0]
    length_low: 0.6
    length_high: 1.4
    width_low: 0.6          # m, the panel's height
    width_high: 1.6
    height_low: 0.0         # m, its lower edge (0: standing on the floor)
    height_high: 1.0
    yaw_max: 3.141592653589793
structure_spacing: 0.7
