# Fillet (inside corner, 90 degrees) along a gentle curve under heavy spatter (0.9), strong arc
# glare (0.8) and pixel noise 6: spatter streaks touch the stripe next to the corner in many
# frames (issue 20). The torch starts 1.5 mm off the seam sideways.
seed: 31
duration_s: 45
workpiece:
  joint: fillet
  groove_angle_deg: 90
  seam:
    points_mm: [[390, -120, 200], [405, -20, 200], [410, 60, 200], [400, 140, 200]]
imaging:
  spatter: 0.9
  arc_glare: 0.8
  corrupt_frame_ratio: 0.01
  pixel_noise: 6
robot:
  start_offset_mm: [0, 1.5, 0]
faults: []
