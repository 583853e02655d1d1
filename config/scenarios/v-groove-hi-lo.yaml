# V-groove with 2 mm hi-lo misalignment (issue 20): the default spatial seam
# (v-groove-spatial.yaml), the plate on the seam's +B side (the simulator's _r side; the
# image left with the reference sensor) 2 mm higher than the other, each moved by 1 mm, so
# the groove centre on the top surface (the midpoint of the bevels' top edges) stays on the
# seam. In the image the two top-surface lines are ~8 px apart at the groove.
#   seamtrack sim --config config/sim-cell.yaml --scenario config/scenarios/v-groove-hi-lo.yaml --json
seed: 22
duration_s: 40
workpiece:
  joint: v_groove
  groove_angle_deg: 60
  root_gap_mm: 1.0
  thickness_mm: 10
  hi_lo_mm: 2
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
