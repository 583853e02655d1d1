# Straight square-butt joint, clean images: the simplest run there is.
#   seamtrack render --config config/sim-cell.yaml --scenario config/scenarios/butt-straight.yaml --out /tmp/frames
seed: 1
duration_s: 45
workpiece:
  joint: butt
  root_gap_mm: 1.0
  thickness_mm: 4
  seam:
    points_mm: [[400, -120, 200], [400, 130, 200]]   # base frame; travel along +Y
imaging:
  spatter: 0
  arc_glare: 0
  corrupt_frame_ratio: 0
  pixel_noise: 2
robot:
  start_offset_mm: [0, 0, 0]
faults: []
