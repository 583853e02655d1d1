# Fillet (inside corner, 90 degrees) along a curve in the XY plane.
seed: 11
duration_s: 45
workpiece:
  joint: fillet
  groove_angle_deg: 90        # angle between the two plates
  seam:
    points_mm: [[380, -120, 200], [420, -40, 200], [440, 40, 200], [420, 130, 200]]
imaging:
  spatter: 0.1
  arc_glare: 0.2
  corrupt_frame_ratio: 0.01
  pixel_noise: 3
robot:
  start_offset_mm: [0, 0, 0]
faults: []
