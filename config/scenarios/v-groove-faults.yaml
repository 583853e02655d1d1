# The issue's example: the default spatial V-groove (v-groove-spatial.yaml: the cell's 10 mm
# plate) with a camera stall at 12 s and a 5 mm robot deviation at 16 s. The torch starts
# before the seam (the look-ahead plus 35 mm) and tracks with the arc on from about 10 s; the supervisor sees no frame for camera_timeout_ms and turns the
# arc off and stops the robot at the first fault (FAULT camera_timeout, docs/safety.md).
#   seamtrack sim --config config/sim-cell.yaml --scenario config/scenarios/v-groove-faults.yaml --json
seed: 7
duration_s: 25
workpiece:
  joint: v_groove
  groove_angle_deg: 60
  root_gap_mm: 1.0
  thickness_mm: 10
  seam:
    points_mm: [[400, -100, 200], [425, -30, 204], [440, 40, 212], [430, 100, 220]]
imaging:
  spatter: 0.3
  arc_glare: 0.3
  corrupt_frame_ratio: 0.02
  pixel_noise: 3
robot:
  start_offset_mm: [0, 2, 1]
faults:
  - {at_s: 12.0, type: camera_stall}
  - {at_s: 16.0, type: robot_deviation, mm: 5}
