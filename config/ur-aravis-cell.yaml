# seamtrack cell configuration: a Universal Robots cell.
#
# GigE Vision camera (Aravis), a UR e-Series arm driven by `speedl` over its script port
# with the pose from its real-time state stream (docs/protocols.md, "ur"), the welding
# power source's arc-on wired to the robot's digital output 0 and its fault to digital
# input 1 (welder.backend robot_io). Addresses and ids are examples: replace them with your
# cell's. Every key is described in docs/config.md, the backends in docs/hardware.md.
#
#   seamtrackd --check-config /etc/seamtrack/ur-cell-1.yaml
#   seamtrack grab --config /etc/seamtrack/ur-cell-1.yaml --frames 20 --out /tmp/grab

cell:
  name: ur-cell-1
  description: UR10e with a GigE laser camera - fillet welds

camera:
  backend: aravis
  width_px: 2592
  height_px: 2048
  roi:                   # the stripe only moves in the middle band of the sensor
    x_px: 0
    y_px: 624
    width_px: 2592
    height_px: 800
  exposure_us: 300
  gain_db: 6
  frame_rate_hz: 100
  frame_timeout_ms: 50
  trigger: free_run
  buffer_count: 16
  aravis:
    device_id: Basler-40012345
    packet_size_bytes: 9000      # jumbo frames are enabled on the camera NIC
    packet_resend: true
    pixel_format: Mono8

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
  backend: tcp
  state_timeout_ms: 12
  max_linear_speed_mm_s: 150
  max_angular_speed_deg_s: 30
  max_linear_accel_mm_s2: 800
  workspace:                   # the robot's reach around its base, with margin
    min_mm: [-1400, -1400, -200]
    max_mm: [1400, 1400, 1600]
  tcp:
    dialect: ur
    host: 192.168.0.10
    port: 30002                # URScript (speedl, stopl, set_standard_digital_out)
    state_port: 30003          # real-time state stream, 500 Hz on e-Series
    cycle_ms: 2
    watchdog_ms: 40            # speedl's time argument: the arm stops if we go quiet

welder:
  backend: robot_io
  robot_io:
    arc_on_output: 0           # standard digital output 0 -> power source "arc on"
    arc_fault_input: 1         # standard digital input 1 <- power source "fault"

safety:
  camera_timeout_ms: 60
  max_invalid_ms: 333
  max_deviation_mm: 3
  max_deviation_deg: 5
  robot_state_timeout_ms: 12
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
  file: /var/log/seamtrack/ur-cell-1.log

control:
  socket_path: /run/seamtrack/seamtrackd.sock
