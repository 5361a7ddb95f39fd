# Tight corridors along the flight direction (x): two floor-to-ceiling walls 0.8-1.1 m apart (0.1-0.25 m
# to spare on each side of the AR.Drone), and a roofed tunnel 1.4 m high.  Redrawn from the seed on
# every reset; starts and goals sit at either end of the room.
description: tight corridors 0.8-1.1 m wide and a 1.4 m high tunnel along x, redrawn every reset
room:
  size: [8.0, 5.0, 3.0]
  obstacles: []
vehicle: ardrone2
start_region: {low: [0.5, 0.6, 0.6], high: [1.1, 4.4, 1.2]}
goal_region: {low: [6.9, 0.6, 0.6], high: [7.5, 4.4, 1.2]}
min_goal_distance: 5.5
random_structures:
  - kind: corridor
    count_min: 1
    count_max: 2
    area_low: [1.5, 0.0]
    area_high: [6.5, 5.0]
    width_low: 0.8          # m, between the walls' inner faces
    width_high: 1.1
    length_low: 1.5
    length_high: 2.8
    thickness: 0.1
  - kind: corridor
    roof: true
    height: 1.4             # m, top of the walls; the roof rests on them
    count_min: 0
    count_max: 1
    area_low: [1.5, 0.0]
    area_high: [6.5, 5.0]
    width_low: 0.8
    width_high: 1.1
    length_low: 1.5
    length_high: 2.5
    thickness: 0.1
structure_spacing: 0.8
