# Indoor rooms off a corridor: an ordinary office door, a door whose jamb meets a
# perpendicular wall (office_2's west wall starts at the jamb: the seed's small-derivative
# case), a glass door with glass sidelights into the meeting room (the laser partly passes,
# partly returns noise), a closed store-room door, and people walking.
#
#   y=8   +--------+   +--------+
#         |office_1|   |office_2|
#   y=2.4 +--[d_o1]+---[d_o2]---+--------------------+
#         |                 corridor                 |
#   y=0   +----[d_store]----+------[= d_meet =]------+
#              store              meeting
name: corridor
seed: 77
start_time_s: 1700001000.0
areas:
  - {id: corridor, kind: indoor, wall_height_m: 2.8, polygon: [[0, 0], [30, 0], [30, 2.4], [0, 2.4], [0, 0]]}
  - {id: office_1, kind: indoor, wall_height_m: 2.8, polygon: [[3, 2.4], [9, 2.4], [9, 8], [3, 8], [3, 2.4]]}
  - {id: office_2, kind: indoor, wall_height_m: 2.8, polygon: [[13, 2.4], [19, 2.4], [19, 8], [13, 8], [13, 2.4]]}
  - {id: store, kind: indoor, wall_height_m: 2.8, polygon: [[4, -4], [10, -4], [10, 0], [4, 0], [4, -4]]}
  - {id: meeting, kind: indoor, wall_height_m: 2.8, polygon: [[20, -6], [28, -6], [28, 0], [20, 0], [20, -6]]}
doors:
  - {id: d_o1, between: [corridor, office_1], center: [6, 2.4], width_m: 0.9}
  - {id: d_o2, between: [corridor, office_2], center: [13.5, 2.4], width_m: 1.0, kind: perpendicular_wall}
  - {id: d_meet, between: [corridor, meeting], center: [24, 0], width_m: 1.2, kind: glass, glass_panel_m: 0.8}
  - {id: d_store, between: [corridor, store], center: [7, 0], width_m: 0.9, state: closed}
obstacles:
  - {id: desk_1, kind: box, height_m: 0.75, polygon: [[7.0, 6.6], [8.6, 6.6], [8.6, 7.6], [7.0, 7.6], [7.0, 6.6]]}
  - {id: shelf_2, kind: box, height_m: 1.8, polygon: [[17.6, 3.5], [18.6, 3.5], [18.6, 6.5], [17.6, 6.5], [17.6, 3.5]]}
  - {id: table_m, kind: box, height_m: 0.75, polygon: [[25.8, -2.4], [27.6, -2.4], [27.6, -1.4], [25.8, -1.4], [25.8, -2.4]]}
  - {id: pillar_c, kind: pillar, center: [10.5, 2.05], radius_m: 0.2, height_m: 2.8}
people:
  - {id: walker_1, path: [[15.0, 2.0], [29.0, 2.0]], speed_mps: 1.1}
  - {id: walker_2, path: [[3.6, 7.4], [6.6, 7.4]], speed_mps: 0.6, radius_m: 0.22}
  - {id: walker_3, path: [[21.0, -5.4], [27.0, -5.4]], speed_mps: 0.8}
route:
  start: [4.2, 1.2]
  start_yaw_deg: 0
  speed_mps: 1.0
  door_speed_mps: 0.45
  turn_rate_radps: 1.2
  approach_m: 1.2
  waypoints:
    - {door: d_o1}                 # corridor -> office_1
    - [6.0, 5.0]
    - {door: d_o1}                 # back into the corridor through the same door
    - {door: d_o2, stand_s: 1.5}   # door next to a perpendicular wall
    - [15.2, 5.0]
    - {door: d_o2}
    - {door: d_meet}               # glass door into the meeting room
    - [24.0, -3.9]
    - {door: d_meet}
    - [26.5, 1.2]
sensors:
  lidar: {rate_hz: 2.0, columns: 240}
  laser: {enabled: true, rate_hz: 10.0, intensities: false}
  front_camera: {rate_hz: 2.0, jpeg_quality: 75}
  rear_camera: {rate_hz: 2.0, jpeg_quality: 75}
  depth_camera: {rate_hz: 1.0}
  odometry: {rate_hz: 20.0}
  ground_truth: {rate_hz: 20.0}
