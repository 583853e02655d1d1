# V-groove in 6 mm plate (issue 20) along the default spatial seam (v-groove-spatial.yaml):
# at the 15 mm pitch the groove is ~80 px wide and ~25 px deep in the image, a third of the
# 10 mm plate's, so the top-surface windows and the groove's bevels hold fewer points.
#   seamtrack sim --config config/sim-cell.yaml --scenario config/scenarios/v-groove-6mm.yaml --json
seed: 23
duration_s: 40
workpiece:
  joint: v_groove
  groove_angle_deg: 60
  root_gap_mm: 1.0
  thickness_mm: 6
  seam:
    points_mm: [[400, -100, 200], [425, -30, 204], [440, 40, 212], [430, 100, 220]]
imaging:
  spatter: 0.3
  arc_glare: 0.3
  corrupt_frame_ratio: 0.01
  pixel_noise: 3
robot:
  start_offset_mm: [0, 2, 1]
faults: []
