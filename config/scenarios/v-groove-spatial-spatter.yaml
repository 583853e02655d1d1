# V-groove along a spatial curve under heavy spatter, strong arc glare, groove reflections,
# holes and jumps in the stripe and 3 % corrupt frames: the extraction's worst day.
seed: 17
duration_s: 60
workpiece:
  joint: v_groove
  groove_angle_deg: 60
  root_gap_mm: 0.5
  thickness_mm: 5
  seam:
    points_mm: [[390, -130, 195], [400, -100, 200], [450, 0, 210], [420, 100, 230], [400, 150, 240]]
imaging:
  spatter: 1.0
  arc_glare: 0.8
  reflections: 0.6
  holes: 0.2
  jumps: 0.1
  corrupt_frame_ratio: 0.03
  pixel_noise: 5
robot:
  start_offset_mm: [0, 2, 1]
faults: []
