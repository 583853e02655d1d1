#pragma once
// The Aravis camera backend (GigE Vision and USB3 Vision through Aravis 0.8): see
// docs/hardware.md, section "Aravis". Created by make_aravis_camera() (backend_factories.hpp).
//
// Start-up (open, start) allocates: the Aravis camera and stream, and camera.buffer_count
// stream buffers of the frame's payload. grab() pops one filled buffer
// (arv_stream_timeout_pop_buffer, bounded by the deadline), converts it into the caller's
// Image8 and gives the buffer back to the stream: no allocation of ours, no exceptions, no
// lock of ours.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/hal/camera.hpp"
#include "seamtrack/hal/error_text.hpp"
#include "seamtrack/hal/clock.hpp"
#include "seamtrack/hal/frame_time.hpp"
#include "seamtrack/hal/pixel_convert.hpp"

#include <array>
#include <atomic>
#include <cstdint>
#include <string>

namespace seamtrack::hal {

/// The interfaces Aravis may use, set before any discovery or open (process-wide in Aravis):
/// `fake` disables GigEVision and USB3Vision, so nothing is ever broadcast.
void aravis_select_interfaces(config::AravisInterfaces which);

/// Unwraps a device frame id into a 64-bit sequence that never goes back: GigE Vision block
/// ids are 16 bits (1 … 65535, 0 invalid) and wrap; a device reset restarts them.
class FrameIdUnwrapper {
 public:
  std::uint64_t next(std::uint64_t raw) noexcept;
  void reset() noexcept { started_ = false; }

 private:
  bool started_ = false;
  std::uint64_t last_raw_ = 0, base_ = 0;
};

class AravisCamera final : public Camera {
 public:
  AravisCamera(const config::CellConfig& cell, Clock& clock);
  ~AravisCamera() override;
  AravisCamera(const AravisCamera&) = delete;
  AravisCamera& operator=(const AravisCamera&) = delete;

  StartupStatus open(const CameraSettings& settings) override;
  StartupStatus start() override;
  void stop() noexcept override;
  int width() const noexcept override { return width_; }
  int height() const noexcept override { return height_; }
  CameraStatus grab(double deadline_s, Image8& dst, FrameMeta& meta) noexcept override;
  const char* last_error() const noexcept override { return error_.c_str(); }
  bool has_exposure_control() const noexcept override { return camera_ != nullptr; }
  /// ExposureTime (arv_camera_set_exposure_time), clamped to the range the camera reported at
  /// open(): a register write over the control channel, one round trip (about 1 ms on GigE),
  /// between two grabs. It allocates only on failure (the GError).
  bool set_exposure(double exposure_s) noexcept override;

  // For tests and diagnostics (the Fake camera tests): the ArvCamera*, ArvDevice* and
  // ArvStream* (nullptr before open() / start()), as void* to keep glib out of this header.
  void* native_camera() const noexcept { return camera_; }
  void* native_device() const noexcept;
  void* native_stream() const noexcept { return stream_; }
  // Test hooks: the Fake camera can neither stop sending nor lose its link by itself.
  /// Stops / restarts the stream's receiving thread (arv_stream_stop_thread /
  /// arv_stream_start_thread): grab() then times out, as when the camera stops sending.
  void pause_stream_for_test() noexcept;
  void resume_stream_for_test() noexcept;
  /// Emits the device's control-lost signal, as Aravis does when the GigE heartbeat fails.
  void emit_control_lost_for_test() noexcept;
  /// The pixel format the camera streams (after open()).
  RawFormat raw_format() const noexcept { return raw_; }

  /// Called from Aravis's thread when the device's control-lost signal fires.
  void on_control_lost() noexcept { control_lost_.store(true, std::memory_order_release); }

 private:
  void close() noexcept;

  Clock& clock_;
  config::AravisCameraConfig cfg_;
  double frame_timeout_s_ = 0;
  int buffer_count_ = 0;
  CameraSettings settings_{};
  void* camera_ = nullptr;  // ArvCamera*
  void* stream_ = nullptr;  // ArvStream*
  unsigned long control_lost_handler_ = 0;
  std::size_t payload_ = 0;
  RawFormat raw_ = RawFormat::mono8;
  int width_ = 0, height_ = 0;
  double exposure_lo_us_ = 0, exposure_hi_us_ = 0;  // the camera's ExposureTime range
  bool streaming_ = false;
  std::atomic<bool> control_lost_{false};
  FrameIdUnwrapper ids_;
  ErrorText error_;  // written and read by the capture thread
};

}  // namespace seamtrack::hal
