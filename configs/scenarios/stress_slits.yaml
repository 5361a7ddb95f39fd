# Slits narrower than the AR.Drone (diameter 2r = 0.6 m): two floor-to-ceiling walls with a vertical gap
# of 0.3-0.55 m between them, at any yaw, and a wall with a horizontal slit of 0.3-0.5 m.  The vehicle
# cannot pass a slit; the path to the goal goes around the walls.  Redrawn from the seed on every reset.
description: vertical and horizontal slits of 0.3-0.55 m, narrower than the vehicle, redrawn every reset
room:
  size: [8.0, 5.0, 3.0]
  obstacles: []
vehicle: ardrone2
start_region: {low: [0.5, 0.6, 0.6], high: [1.1, 4.4, 2.4]}
goal_region: {low: [6.9, 0.6, 0.6], high: [7.5, 4.4, 2.4]}
min_goal_distance: 5.5
random_structures:
  - kind: slit
    orientation: vertical
    count_min: 1
    count_max: 2
    area_low: [1.5, 0.0]
    area_high: [6.5, 5.0]
    gap_low: 0.3
    gap_high: 0.55
    wall_length_low: 0.5
    wall_length_high: 1.0
    thickness: 0.1
    yaw_max: 3.141592653589793
  - kind: slit
    orientation: horizontal
    count_min: 0
    count_max: 1
    area_low: [1.5, 0.0]
    area_high: [6.5, 5.0]
    gap_low: 0.3
    gap_high: 0.5
    wall_length_low: 1.0
    wall_length_high: 1.6
    thickness: 0.1
    slit_height_low: 0.8    # m, centre of the slit
    slit_height_high: 2.0
    yaw_max: 1.5707963267948966
structure_spacing: 0.8
