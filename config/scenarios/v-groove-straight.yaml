# Straight V-groove (60 degrees, 0.5 mm root gap, 5 mm plate), light noise, torch started
# 2 mm off the seam sideways and 1 mm high.
seed: 7
duration_s: 45
workpiece:
  joint: v_groove
  groove_angle_deg: 60
  root_gap_mm: 0.5
  thickness_mm: 5
  seam:
    points_mm: [[400, -120, 200], [400, 130, 200]]
imaging:
  spatter: 0
  arc_glare: 0.1
  corrupt_frame_ratio: 0
  pixel_noise: 3
robot:
  start_offset_mm: [2, 0, 1]
faults: []
