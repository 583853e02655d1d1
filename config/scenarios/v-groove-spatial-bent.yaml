# A strongly bent spatial V-groove (issue 20): the seam turns twice as sharply in the plane
# as the default scenario's (v-groove-spatial.yaml) and climbs 40 mm, so the plates swept
# along it, cut by the laser plane 50 mm ahead of the torch, are visibly curved in the image:
# the two top-surface lines far from the groove disagree by several degrees. The V-groove
# model fits the top surface next to the groove only (docs/extraction-features.md).
#   seamtrack sim --config config/sim-cell.yaml --scenario config/scenarios/v-groove-spatial-bent.yaml --json
seed: 21
duration_s: 45
workpiece:
  joint: v_groove
  groove_angle_deg: 60
  root_gap_mm: 1.0
  thickness_mm: 10
  seam:
    points_mm: [[395, -110, 195], [440, -40, 203], [470, 30, 218], [440, 100, 235]]
imaging:
  spatter: 0.3
  arc_glare: 0.3
  corrupt_frame_ratio: 0.01
  pixel_noise: 3
robot:
  start_offset_mm: [0, 2, 1]
faults: []
