# seamtrack cell configuration: the simulated cell.
#
# Everything runs in-process (simulated camera, robot and welder), so this file is what
# the tests, the benchmarks and a first `seamtrackd --check-config` use. Keys carry their
# unit (_mm, _deg, _ms, _hz, ...); every key is described in docs/config.md.
#
#   seamtrackd --check-config config/sim-cell.yaml

cell:
  name: sim-cell-1
  description: Simulated V-groove cell (no hardware)

camera:
  backend: sim
  width_px: 1536
  height_px: 1024
  exposure_us: 500
  gain_db: 0
  auto_exposure:            # shorter exposures while the arc's glare saturates beside the stripe
    enabled: true
    min_exposure_us: 20
    target_gray: 128
  frame_rate_hz: 30
  frame_timeout_ms: 200
  trigger: free_run
  buffer_count: 8
  sim:
    stripe_width_px: 5

calibration:
  # The simulated sensor (docs/simulator.md): the laser plane stands across the seam 50 mm
  # ahead of the torch tip (x_tool = 50 mm); the camera looks at the laser line from 150 mm
  # at 25 deg to the laser plane. 0.1 mm per pixel across the seam (RTTW: 1 px ~ 0.1 mm).
  intrinsics:
    fx_px: 1500.0
    fy_px: 1500.0
    cx_px: 768.0
    cy_px: 512.0
  distortion:
    model: brown
    k1: -0.05
    k2: 0.02
    p1: 0.0
    p2: 0.0
    k3: 0.0
  laser_plane:           # camera frame: crosses the optical axis at z = 150 mm
    a: 0.0
    b: -0.906308
    c: 0.422618
    d_mm: -63.3927
  hand_eye:
    tool_T_camera:       # tool frame: +Z along the torch into the work, +X the travel direction
      xyz_mm: [-13.3927, 0.0, -135.946]
      rpy_deg: [25.0, 0.0, 90.0]

joint:
  type: v_groove
  groove_angle_deg: 60
  root_gap_mm: 1.0
  thickness_mm: 10

tracking:
  travel_speed_mm_s: 8
  look_ahead_mm: 50
  downsample_distance_mm: 1.0
  pauta_window: 20
  pauta_k_sigma: 2.0
  fit_neighbours: 5
  travel_angle_deg: 10
  work_angle_deg: 0
  pitch_mm: 15
  control_rate_hz: 250
  extraction: barycentre

robot:
  backend: sim
  state_timeout_ms: 20
  max_linear_speed_mm_s: 100
  max_angular_speed_deg_s: 45
  max_linear_accel_mm_s2: 1000
  sim:
    lag_ms: 8
    dead_time_ms: 4
    state_rate_hz: 125
    pose_noise_mm: 0.01

welder:
  backend: sim
  sim:
    arc_on_delay_ms: 50
    arc_off_delay_ms: 10

safety:
  # 7.5 frame periods: this cell runs on development machines without real-time rights
  # (realtime.policy warn), where a busy CPU can hold the capture thread back by 100 ms. A real
  # cell with SCHED_FIFO threads uses about 3 frame periods (config/example-aravis-tcp.yaml).
  camera_timeout_ms: 250
  max_invalid_ms: 333
  max_deviation_mm: 5
  max_deviation_deg: 5
  robot_state_timeout_ms: 100
  heartbeat_timeout_ms: 500
  flight_recorder_cycles: 5000

realtime:
  policy: warn           # a development machine: run even without real-time rights
  lock_memory: false
  threads:
    capture:    {priority: 0, cpu: -1}
    extraction: {priority: 0, cpu: -1}
    planner:    {priority: 0, cpu: -1}
    motion:     {priority: 0, cpu: -1}
    supervisor: {priority: 0, cpu: -1}

logging:
  level: info
  rate_limit_ms: 1000
  queue_size: 8192

control:
  socket_path: /tmp/seamtrack-sim-cell-1.sock
