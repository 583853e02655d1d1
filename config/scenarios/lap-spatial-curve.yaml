# Lap joint (3 mm top sheet) along a spatial curve: the seam climbs 45 mm over its length.
seed: 13
duration_s: 55
workpiece:
  joint: lap
  thickness_mm: 3
  seam:
    points_mm: [[390, -130, 195], [400, -100, 200], [450, 0, 210], [420, 100, 230], [400, 150, 240]]
imaging:
  spatter: 0.2
  arc_glare: 0.2
  corrupt_frame_ratio: 0.01
  pixel_noise: 3
robot:
  start_offset_mm: [0, 1, 0]
faults: []
