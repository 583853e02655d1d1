# Straight V-groove, no arc, with stripes that look like the real sensor's images
# (docs/simulator.md, "What real stripes look like"): wider, lopsided, grainy, only partly saturated
# stripes with a scattered-light skirt and a faint second line 35 px above (over part of it), on a black
# background. tests/unit/test_sim_realism.cpp checks the preset's statistics against the
# 13 real images.
#   seamtrack render --config config/sim-cell.yaml --scenario config/scenarios/real-sensor-look.yaml --out /tmp/frames
seed: 3
duration_s: 45
workpiece:
  joint: v_groove
  groove_angle_deg: 60
  root_gap_mm: 0.5
  thickness_mm: 5
  plate_width_mm: 60
  seam:
    points_mm: [[400, -120, 200], [400, 130, 200]]   # base frame; travel along +Y
imaging:
  realism: real_sensor      # the keys below it would override the preset's values
robot:
  start_offset_mm: [0, 0, 0]
faults: []
