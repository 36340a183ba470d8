name: box_room
seed: 1
areas:
- id: room
  kind: indoor
  wall_height_m: 3.0
  polygon:
  - - 0
    - 0
  - - 10.0
    - 0
  - - 10.0
    - 6.0
  - - 0
    - 6.0
  - - 0
    - 0
route:
  start:
  - 3.0
  - 2.0
  start_yaw_deg: 17.188733853924695
  waypoints:
  - point:
    - 3.0
    - 2.0
    stand_s: 1.0
  end_stand_s: 0.0
  ? 'sp

    eed'
  : 1.0
sensors:
  lidar:
    rate_hz: 5.0
    columns: 360
  laser:
    enabled: true
    rate_hz: 10.0
  front_camera:
    rate_hz: 1.0
  rear_camera:
    rate_hz: 1.0
  depth_camera:
    rate_hz: 1.0
  odometry:
    rate_hz: 20.0
  ground_truth:
    rate_hz: 20.0
