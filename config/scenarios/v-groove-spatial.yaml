# The default closed-loop scenario (issue 5): a V-groove along a spatial curve (the seam
# turns in the plane and climbs 20 mm) under moderate spatter and arc glare, 1 % corrupt
# frames, torch started 2 mm off the seam sideways and 1 mm high. The 10 mm plate is the
# cell's joint (config/sim-cell.yaml); with the 15 mm pitch a 5 mm plate's groove is too small
# in the image for the extractor today (docs/pipeline.md, "Known limits").
#   seamtrack sim --config config/sim-cell.yaml --scenario config/scenarios/v-groove-spatial.yaml --json
seed: 5
duration_s: 40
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
  corrupt_frame_ratio: 0.01
  pixel_noise: 3
robot:
  start_offset_mm: [0, 2, 1]
faults: []
