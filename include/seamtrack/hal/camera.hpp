#pragma once
// Camera HAL: a laser camera that streams 8-bit mono frames into buffers the caller
// allocated at start-up.
#include "seamtrack/hal/image.hpp"
#include "seamtrack/hal/status.hpp"

#include <cstdint>

namespace seamtrack::hal {

enum class CameraStatus : std::uint8_t {
  ok,             // a complete frame was written into the buffer
  timeout,        // no frame before the deadline
  error,          // a frame was lost or incomplete, or the device reported an error
  disconnected,   // the device is gone (unplugged, control lost)
  not_streaming,  // grab() called before start() or after stop()
};
const char* to_string(CameraStatus s);

struct FrameMeta {
  std::uint64_t sequence = 0;  // frame counter from the device (gaps = lost frames)
  double t_s = 0;              // exposure time stamp on the cell's monotonic clock
  CameraStatus status = CameraStatus::ok;
};

/// Settings the camera is opened with (from the cell config's camera section).
struct CameraSettings {
  int roi_x_px = 0, roi_y_px = 0, roi_width_px = 0, roi_height_px = 0;
  double exposure_s = 0;
  double gain_db = 0;
  double frame_rate_hz = 0;
  bool hardware_trigger = false;
};

class Camera {
 public:
  virtual ~Camera() = default;

  // Start-up (may allocate, may take time; failures come back with a message).
  virtual StartupStatus open(const CameraSettings& settings) = 0;
  virtual StartupStatus start() = 0;
  virtual void stop() noexcept = 0;
  /// Frame size after open() (the ROI).
  virtual int width() const noexcept = 0;
  virtual int height() const noexcept = 0;

  // Steady state: no allocation, no exceptions.
  /// Waits until deadline_s (the cell's clock) for the next frame and writes it into dst,
  /// which must have width() x height() pixels.
  virtual CameraStatus grab(double deadline_s, Image8& dst, FrameMeta& meta) noexcept = 0;
  /// Whether set_exposure() works on this camera (after open()).
  virtual bool has_exposure_control() const noexcept { return false; }
  /// Changes the exposure time while streaming (the auto-exposure, camera.auto_exposure),
  /// called between grabs from the thread that grabs. Takes effect from a later frame (the
  /// next in the simulator, one or two later on a real camera). false when it failed or the
  /// camera has no such control (last_error() says why, when has_exposure_control()).
  virtual bool set_exposure(double exposure_s) noexcept {
    (void)exposure_s;
    return false;
  }
  /// What went wrong in the last call that did not return ok (a static or preallocated
  /// string, valid until the next call).
  virtual const char* last_error() const noexcept = 0;
};

}  // namespace seamtrack::hal
