# seamtrack cell configuration: a cell run by a PLC.
#
# A UVC/V4L2 laser camera, a gantry whose motion controller takes velocity setpoints and
# returns the tool pose over Modbus/TCP (the PLC's register map: docs/protocols.md,
# "Modbus"), and a welding power source on the CAN bus (SocketCAN, node 5). Addresses and
# ids are examples: replace them with your cell's. Every key is described in
# docs/config.md, the backends in docs/hardware.md.
#
#   seamtrackd --check-config /etc/seamtrack/plc-cell-2.yaml

cell:
  name: plc-cell-2
  description: Gantry cell 2 - long fillet welds on stiffened panels

camera:
  backend: v4l2
  width_px: 2592
  height_px: 2048
  roi:                   # cropped in software: V4L2 streams the full sensor
    x_px: 0
    y_px: 624
    width_px: 2592
    height_px: 800
  exposure_us: 300
  gain_db: 6
  frame_rate_hz: 100
  frame_timeout_ms: 50
  trigger: free_run     # V4L2 has no hardware trigger
  buffer_count: 16
  v4l2:
    device: /dev/v4l/by-id/usb-laser-camera-video-index0   # stable name, not /dev/video0
    pixel_format: Y12

calibration:                     # from `seamtrack calibrate`, 2592 x 2048 full frame
  intrinsics:
    fx_px: 4815.2
    fy_px: 4813.7
    cx_px: 1301.4
    cy_px: 1018.9
  distortion:
    model: brown
    k1: -0.1123
    k2: 0.2141
    p1: 0.00031
    p2: -0.00017
    k3: -0.0462
  laser_plane:
    a: 0.0132
    b: 0.9024
    c: 0.4307
    d_mm: -68.41
  hand_eye:
    tool_T_camera:
      xyz_mm: [48.62, -1.37, 131.05]
      rpy_deg: [0.41, 24.87, 89.66]

joint:
  type: fillet
  groove_angle_deg: 90
  root_gap_mm: 0
  thickness_mm: 6

tracking:
  travel_speed_mm_s: 12
  look_ahead_mm: 50.5
  downsample_distance_mm: 1.0
  pauta_window: 20
  pauta_k_sigma: 2.0
  fit_neighbours: 5
  travel_angle_deg: 10
  work_angle_deg: 45
  pitch_mm: 15
  control_rate_hz: 250
  extraction: steger

robot:
  backend: modbus
  state_timeout_ms: 12
  max_linear_speed_mm_s: 150
  max_angular_speed_deg_s: 30
  max_linear_accel_mm_s2: 800
  workspace:                   # the gantry's travel
    min_mm: [0, -500, -100]
    max_mm: [12000, 3500, 900]
  modbus:
    host: 192.168.0.30
    port: 502
    unit_id: 1
    cycle_ms: 4
    response_timeout_ms: 10
    link_timeout_ms: 40
    value_type: float32
    word_order: low_first      # many PLCs put the low word first: check at commissioning
    command_register: 0        # 6 x float32: vx vy vz (mm/s), wx wy wz (rad/s)
    heartbeat_register: 12     # incremented every cycle; the PLC stops the axes when it freezes
    pose_register: 100         # 6 x float32: x y z (mm), rx ry rz (rad)
    fault_register: 120        # non-zero: the motion controller's fault code
    enable_coil: 0             # set by the PLC when the cell is ready to move

welder:
  backend: socketcan
  socketcan:
    interface: can0
    node_id: 5                 # command 0x205, our heartbeat 0x105, its status 0x185
    arc_on_data: "01"
    arc_off_data: "00"
    heartbeat_period_ms: 50
    status_timeout_ms: 200

safety:
  camera_timeout_ms: 60
  max_invalid_ms: 333
  max_deviation_mm: 3
  max_deviation_deg: 5
  robot_state_timeout_ms: 20
  heartbeat_timeout_ms: 200
  flight_recorder_cycles: 10000

realtime:
  policy: enforce        # production: refuse to start without real-time scheduling
  lock_memory: true
  threads:               # cores 2-5 are isolated (isolcpus=2-5 nohz_full=2-5)
    capture:    {priority: 70, cpu: 2}
    extraction: {priority: 60, cpu: 3}
    planner:    {priority: 50, cpu: 4}
    motion:     {priority: 80, cpu: 5}
    supervisor: {priority: 90, cpu: 5}

logging:
  level: info
  rate_limit_ms: 1000
  queue_size: 8192
  file: /var/log/seamtrack/plc-cell-2.log

control:
  socket_path: /run/seamtrack/seamtrackd.sock
