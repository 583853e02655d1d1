#pragma once
// The V4L2 camera backend (Video4Linux2, mmap streaming): see docs/hardware.md, section
// "V4L2". Created by make_v4l2_camera() (backend_factories.hpp).
//
// open() opens and checks the device node, sets the full-sensor format
// (camera.width_px x camera.height_px in camera.v4l2.pixel_format), the frame rate and the
// exposure; start() maps camera.buffer_count driver buffers (VIDIOC_REQBUFS, MMAP), queues
// them and starts streaming. grab() polls with the deadline, dequeues one buffer, converts its
// ROI (cropped here: V4L2 drivers rarely crop) into the caller's Image8 and queues it again: no
// allocation, no exceptions, no locks.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/hal/camera.hpp"
#include "seamtrack/hal/error_text.hpp"
#include "seamtrack/hal/clock.hpp"
#include "seamtrack/hal/pixel_convert.hpp"

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace seamtrack::hal {

// ---- pure helpers (unit-tested without a device) ----

/// The V4L2 fourcc of a configured pixel format (V4L2_PIX_FMT_GREY ...).
std::uint32_t fourcc_of(config::V4l2PixelFormat f);
RawFormat v4l2_raw_format(config::V4l2PixelFormat f);
/// "GREY", "Y10 ", "YUYV", or the four characters of any fourcc ("0x%08x" if not printable).
std::string fourcc_name(std::uint32_t fourcc);

/// Checks that `path` can be a video device before it is opened: "" when it is a character
/// device, else the reason ("no such device", "is a directory", "is a regular file", ...),
/// prefixed with the path.
std::string check_device_node(const std::string& path);

/// What is wrong with the format the driver answered VIDIOC_S_FMT with ("" when it is the one
/// asked for). `offered` = the fourccs VIDIOC_ENUM_FMT lists.
std::string format_mismatch(std::uint32_t want_fourcc, int want_w, int want_h, std::uint32_t got_fourcc, int got_w,
                            int got_h, const std::vector<std::uint32_t>& offered);

/// Unwraps V4L2's 32-bit buffer sequence into a 64-bit one that never goes back.
class SequenceUnwrapper {
 public:
  std::uint64_t next(std::uint32_t raw) noexcept;
  void reset() noexcept { started_ = false; }

 private:
  bool started_ = false;
  std::uint32_t last_ = 0;
  std::uint64_t high_ = 0;
};

class V4l2Camera final : public Camera {
 public:
  V4l2Camera(const config::CellConfig& cell, Clock& clock);
  ~V4l2Camera() override;
  V4l2Camera(const V4l2Camera&) = delete;
  V4l2Camera& operator=(const V4l2Camera&) = delete;

  StartupStatus open(const CameraSettings& settings) override;
  StartupStatus start() override;
  void stop() noexcept override;
  int width() const noexcept override { return width_; }
  int height() const noexcept override { return height_; }
  CameraStatus grab(double deadline_s, Image8& dst, FrameMeta& meta) noexcept override;
  const char* last_error() const noexcept override { return error_.c_str(); }
  /// The device took V4L2_CID_EXPOSURE_ABSOLUTE at open().
  bool has_exposure_control() const noexcept override { return exposure_control_; }
  /// V4L2_CID_EXPOSURE_ABSOLUTE (VIDIOC_S_CTRL), in the control's unit of 100 us (at least 1):
  /// one ioctl between two grabs, no allocation.
  bool set_exposure(double exposure_s) noexcept override;

 private:
  struct Mapped {
    void* start = nullptr;
    std::size_t length = 0;
  };
  void close() noexcept;
  void unmap() noexcept;
  StartupStatus fail(const std::string& what);

  Clock& clock_;
  config::V4l2CameraConfig cfg_;
  int sensor_w_ = 0, sensor_h_ = 0;
  int buffer_count_ = 0;
  CameraSettings settings_{};
  int fd_ = -1;
  RawFormat raw_ = RawFormat::mono8;
  std::size_t stride_ = 0, image_bytes_ = 0;
  int width_ = 0, height_ = 0;
  std::vector<Mapped> buffers_;
  bool streaming_ = false;
  bool exposure_control_ = false;
  SequenceUnwrapper seq_;
  ErrorText error_;  // written and read by the capture thread
};

}  // namespace seamtrack::hal
