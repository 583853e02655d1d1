# The default scenario's seam (v-groove-spatial.yaml) under heavy spatter, groove
# reflections, holes and jumps in the stripe, strong pixel noise and 5 % corrupt frames
# (issue 5's second target). The arc glare stays moderate: at 0.8 the glare, centred on the
# torch tip, covers the stripe once the torch stands at its 15 mm pitch and the extractor
# refuses most frames today (docs/pipeline.md, "Known limits").
#   seamtrack sim --config config/sim-cell.yaml --scenario config/scenarios/v-groove-spatial-heavy.yaml --json
seed: 17
duration_s: 40
workpiece:
  joint: v_groove
  groove_angle_deg: 60
  root_gap_mm: 1.0
  thickness_mm: 10
  seam:
    points_mm: [[400, -100, 200], [425, -30, 204], [440, 40, 212], [430, 100, 220]]
imaging:
  spatter: 1.0
  arc_glare: 0.3
  reflections: 0.6
  holes: 0.2
  jumps: 0.1
  corrupt_frame_ratio: 0.05
  pixel_noise: 5
robot:
  start_offset_mm: [0, 2, 1]
faults: []
