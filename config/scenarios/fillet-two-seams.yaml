# Two fillet welds in one cell, one each side of a 10 mm stiffener standing on a plate along
# y: the torch tracks the first, in the corner of the stiffener's -x face; the second, in
# the corner of its +x face 10 mm away, must not be taken for it. A multi-weld job puts its
# welds in a cell like this one (docs/jobs.md; docs/simulator.md "Several workpieces").
seed: 12
duration_s: 45
workpiece:
  joint: fillet
  groove_angle_deg: 90
  up: [-1, 0, 1]              # out of the corner: between the plate's +z and the face's -x
  seam:
    points_mm: [[380, -100, 200], [380, 100, 200]]
more_workpieces:
  - joint: fillet
    groove_angle_deg: 90
    up: [1, 0, 1]
    seam:
      points_mm: [[390, -100, 200], [390, 100, 200]]
imaging:
  pixel_noise: 2
robot:
  start_offset_mm: [0, 0, 0]
faults: []
