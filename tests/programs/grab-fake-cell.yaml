# A cell whose camera is Aravis's in-process Fake camera (tests/programs/grab.sh).
# camera.aravis.interfaces: fake keeps GigE Vision and USB3 Vision off: nothing is broadcast.
# The robot and welder are never touched by `seamtrack grab`.
cell:
  name: grab-fake
camera:
  backend: aravis
  width_px: 2048
  height_px: 2048
  roi: {x_px: 100, y_px: 200, width_px: 320, height_px: 96}
  exposure_us: 10000
  frame_rate_hz: 50
  frame_timeout_ms: 200
  buffer_count: 4
  aravis:
    device_id: Fake_1
    interfaces: fake
    pixel_format: Mono8
calibration:
  intrinsics: {fx_px: 3000, fy_px: 3000, cx_px: 1024, cy_px: 1024}
  laser_plane: {a: 0, b: 0.906308, c: 0.422618, d_mm: -63.39}
  hand_eye:
    tool_T_camera: {xyz_mm: [0, 0, 100], rpy_deg: [0, 0, 0]}
joint:
  type: v_groove
tracking:
  travel_speed_mm_s: 10
robot:
  backend: sim
welder:
  backend: sim
