# The Map Manager seed's Fig. 1: two indoor and two outdoor areas, four doors, and a tour
# that starts in hall_a (map 0), sets a candidate in front of the north door, leaves by the
# south door into yard_south (map 1), enters lab_b (map 2), stands in front of lab_b's north
# door (candidate) and passes it into yard_north (map 3), closes the loop back into hall_a by
# the north door, and finally revisits yard_south through the door it first came through.
#
#   y=26 ..................... open space (no wall) .....................
#        |                        yard_north (outdoor)                   |
#   y=7  |-------[d_nh]-------|##########|--------[d_ln]------|----------|
#        |      hall_a        |##########|       lab_b        |##########|
#   y=0  |-------[d_hs]-------|##########|--------[d_sl]------|----------|
#        |                        yard_south (outdoor)                   |
#   y=-22 .................... open space (no wall) .....................
name: campus
seed: 2020
start_time_s: 1700000000.0
areas:
  - id: hall_a
    kind: indoor
    wall_height_m: 3.0
    polygon: [[0, 0], [8, 0], [8, 7], [0, 7], [0, 0]]
  - id: lab_b
    kind: indoor
    wall_height_m: 3.2
    polygon: [[16, 0], [25, 0], [25, 7], [16, 7], [16, 0]]
  - id: yard_south
    kind: outdoor
    wall_height_m: 10.0
    polygon: [[-18, -22], [42, -22], [42, 0], [-18, 0], [-18, -22]]
    open_edges: [0]
  - id: yard_north
    kind: outdoor
    wall_height_m: 10.0
    polygon: [[-18, 7], [42, 7], [42, 30], [-18, 30], [-18, 7]]
    open_edges: [2]
doors:
  - {id: d_hs, between: [hall_a, yard_south], center: [5, 0], width_m: 1.0}
  - {id: d_sl, between: [yard_south, lab_b], center: [18.5, 0], width_m: 1.2}
  - {id: d_ln, between: [lab_b, yard_north], center: [21, 7], width_m: 1.0}
  - {id: d_nh, between: [yard_north, hall_a], center: [3, 7], width_m: 1.0}
obstacles:
  - {id: tree_s1, kind: tree, center: [9.5, -8.0], radius_m: 0.25, height_m: 7}
  - {id: tree_s2, kind: tree, center: [15.0, -9.5], radius_m: 0.3, height_m: 8}
  - {id: tree_s3, kind: tree, center: [2.0, -12.0], radius_m: 0.2, height_m: 6}
  - {id: pole_s1, kind: pole, center: [12.5, -2.5], radius_m: 0.06, height_m: 5}
  - {id: pole_s2, kind: pole, center: [25.0, -3.0], radius_m: 0.06, height_m: 5}
  - {id: tree_n1, kind: tree, center: [17.0, 14.0], radius_m: 0.3, height_m: 8}
  - {id: tree_n2, kind: tree, center: [8.0, 15.5], radius_m: 0.25, height_m: 7}
  - {id: pole_n1, kind: pole, center: [11.0, 9.5], radius_m: 0.06, height_m: 5}
  - {id: desk_a, kind: box, height_m: 0.75, polygon: [[5.5, 4.0], [7.2, 4.0], [7.2, 5.0], [5.5, 5.0], [5.5, 4.0]]}
  - {id: bench_b, kind: box, height_m: 0.9, polygon: [[22.5, 2.0], [24.3, 2.0], [24.3, 3.0], [22.5, 3.0], [22.5, 2.0]]}
people:
  - {id: walker_n, path: [[2, 20], [30, 20]], speed_mps: 1.2}
route:
  start: [1.5, 3.0]
  start_yaw_deg: 0
  speed_mps: 1.0
  door_speed_mps: 0.4
  turn_rate_radps: 0.9
  approach_m: 1.2
  waypoints:
    - {door: d_nh, pass: false, stand_s: 2.5}   # link-point candidate in front of the north door
    - {door: d_hs}                               # hall_a -> yard_south (map 0 -> map 1)
    - [10.5, -4.5]
    - {door: d_sl}                               # yard_south -> lab_b (map 1 -> map 2)
    - [20.0, 3.5]
    - {door: d_ln, stand_s: 2.5}                 # candidate, then lab_b -> yard_north (map 3)
    - [14.0, 11.0]
    - {door: d_nh}                               # loop closure: yard_north -> hall_a by another door
    - {door: d_hs}                               # revisit yard_south through the same door
    - [7.0, -3.5]
sensors:
  lidar: {rate_hz: 2.0, columns: 240}
  laser: {enabled: true, rate_hz: 10.0, intensities: false}
  front_camera: {rate_hz: 2.0, jpeg_quality: 75}
  rear_camera: {rate_hz: 2.0, jpeg_quality: 75}
  depth_camera: {rate_hz: 1.0}
  odometry: {rate_hz: 20.0}
  ground_truth: {rate_hz: 20.0}
