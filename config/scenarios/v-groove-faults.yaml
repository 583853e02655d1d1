# The issue's example: a V-groove with a camera stall at 8 s and a 5 mm robot deviation at
# 12 s. The supervisor must turn the arc off at the first one.
seed: 7
duration_s: 20
workpiece:
  joint: v_groove
  groove_angle_deg: 60
  root_gap_mm: 0.5
  thickness_mm: 5
  seam:
    points_mm: [[400, -100, 200], [450, 0, 210], [420, 100, 230], [400, 150, 240]]
imaging:
  spatter: 0.3
  arc_glare: 0.3
  corrupt_frame_ratio: 0.02
  pixel_noise: 3
robot:
  start_offset_mm: [0, 2, 1]
faults:
  - {at_s: 8.0, type: camera_stall}
  - {at_s: 12.0, type: robot_deviation, mm: 5}
