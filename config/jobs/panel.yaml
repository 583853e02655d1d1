# A stiffened panel: base plate and three flat-bar stiffeners, each a part; a fillet
# weld each side of each stiffener's foot. Written by `seamtrack cloud --write-panel`.
name: panel
model:
  reference_part: plate
  parts:
    - {name: plate, file: plate.stl}
    - {name: stiffener_1, file: stiffener_1.stl}
    - {name: stiffener_2, file: stiffener_2.stl}
    - {name: stiffener_3, file: stiffener_3.stl}
welds:
  - name: stiffener_1_a
    part: stiffener_1
    joint: fillet
    start_mm: [50, 70, 10]
    end_mm: [550, 70, 10]
    start_posture_rpy_deg: [-135, -0, 0]
    scan_direction: [1, 0, 0]
    travel_angle_deg: 0
    work_angle_deg: 0
    pitch_mm: 15
    posture_change:
      at_mm: [300, 70, 10]
      travel_angle_deg: 10
      work_angle_deg: -5
      pitch_mm: 14
  - name: stiffener_1_b
    part: stiffener_1
    joint: fillet
    start_mm: [50, 80, 10]
    end_mm: [550, 80, 10]
    start_posture_rpy_deg: [135, -0, 0]
    scan_direction: [1, 0, 0]
    travel_angle_deg: 0
    work_angle_deg: 0
    pitch_mm: 15
  - name: stiffener_2_a
    part: stiffener_2
    joint: fillet
    start_mm: [50, 180, 10]
    end_mm: [470, 180, 10]
    start_posture_rpy_deg: [-135, -0, 0]
    scan_direction: [1, 0, 0]
    travel_angle_deg: 0
    work_angle_deg: 0
    pitch_mm: 15
  - name: stiffener_2_b
    part: stiffener_2
    joint: fillet
    start_mm: [50, 190, 10]
    end_mm: [470, 190, 10]
    start_posture_rpy_deg: [135, -0, 0]
    scan_direction: [1, 0, 0]
    travel_angle_deg: 0
    work_angle_deg: 0
    pitch_mm: 15
  - name: stiffener_3_a
    part: stiffener_3
    joint: fillet
    start_mm: [110, 310, 10]
    end_mm: [550, 310, 10]
    start_posture_rpy_deg: [-135, -0, 0]
    scan_direction: [1, 0, 0]
    travel_angle_deg: 0
    work_angle_deg: 0
    pitch_mm: 15
  - name: stiffener_3_b
    part: stiffener_3
    joint: fillet
    start_mm: [110, 320, 10]
    end_mm: [550, 320, 10]
    start_posture_rpy_deg: [135, -0, 0]
    scan_direction: [1, 0, 0]
    travel_angle_deg: 0
    work_angle_deg: 0
    pitch_mm: 15
localisation:
  max_depth_mm: 2500
  min_fitness: 0.6
  max_rmse_mm: 2
