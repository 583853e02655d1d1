// The V4L2 camera backend. See v4l2_camera.hpp and docs/hardware.md ("V4L2").
#include "v4l2_camera.hpp"

#include "seamtrack/hal/backend_factories.hpp"
#include "seamtrack/hal/frame_time.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <memory>

namespace seamtrack::hal {

namespace {

int xioctl(int fd, unsigned long request, void* arg) noexcept {
  int r = 0;
  do {
    r = ::ioctl(fd, request, arg);
  } while (r == -1 && errno == EINTR);
  return r;
}

std::string errno_text(int e) { return std::strerror(e); }

double monotonic_s() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

std::string fourcc_list(const std::vector<std::uint32_t>& v) {
  std::string s;
  for (std::uint32_t f : v) s += (s.empty() ? "" : ", ") + fourcc_name(f);
  return s.empty() ? "none" : s;
}

}  // namespace

std::uint32_t fourcc_of(config::V4l2PixelFormat f) {
  switch (f) {
    case config::V4l2PixelFormat::grey: return V4L2_PIX_FMT_GREY;
    case config::V4l2PixelFormat::y10: return V4L2_PIX_FMT_Y10;
    case config::V4l2PixelFormat::y12: return V4L2_PIX_FMT_Y12;
    case config::V4l2PixelFormat::y16: return V4L2_PIX_FMT_Y16;
    case config::V4l2PixelFormat::yuyv: return V4L2_PIX_FMT_YUYV;
  }
  return V4L2_PIX_FMT_GREY;
}

RawFormat v4l2_raw_format(config::V4l2PixelFormat f) {
  switch (f) {
    case config::V4l2PixelFormat::grey: return RawFormat::mono8;
    case config::V4l2PixelFormat::y10: return RawFormat::mono10;
    case config::V4l2PixelFormat::y12: return RawFormat::mono12;
    case config::V4l2PixelFormat::y16: return RawFormat::mono16;
    case config::V4l2PixelFormat::yuyv: return RawFormat::yuyv;
  }
  return RawFormat::mono8;
}

std::string fourcc_name(std::uint32_t f) {
  std::string s;
  for (int i = 0; i < 4; ++i) {
    const auto c = static_cast<char>((f >> (8 * i)) & 0xffu);
    if (c < 32 || c > 126) {
      char hex[16];
      std::snprintf(hex, sizeof hex, "0x%08x", f);
      return hex;
    }
    s += c;
  }
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

std::string check_device_node(const std::string& path) {
  if (path.empty()) return "camera.v4l2.device is empty (expected a device node such as /dev/video0)";
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    const int e = errno;
    if (e == ENOENT)
      return path + ": no such device (is the camera plugged in? `ls /dev/video*` and `v4l2-ctl --list-devices` "
                    "list the video devices)";
    if (e == EACCES) return path + ": permission denied (the service user needs to be in group video)";
    return path + ": " + errno_text(e);
  }
  if (S_ISDIR(st.st_mode)) return path + ": is a directory, not a video device node";
  if (S_ISREG(st.st_mode)) return path + ": is a regular file, not a video device node";
  if (!S_ISCHR(st.st_mode)) return path + ": is not a character device (not a video device node)";
  return {};
}

std::string format_mismatch(std::uint32_t want_fourcc, int want_w, int want_h, std::uint32_t got_fourcc, int got_w,
                            int got_h, const std::vector<std::uint32_t>& offered) {
  if (got_fourcc != want_fourcc)
    return "the device does not support pixel format " + fourcc_name(want_fourcc) +
           " (camera.v4l2.pixel_format; it offers: " + fourcc_list(offered) + ")";
  if (got_w != want_w || got_h != want_h)
    return "the device set " + std::to_string(got_w) + "x" + std::to_string(got_h) + " instead of " +
           std::to_string(want_w) + "x" + std::to_string(want_h) + " in " + fourcc_name(want_fourcc) +
           " (camera.width_px x camera.height_px; `v4l2-ctl --list-formats-ext` lists the sizes it supports)";
  return {};
}

std::uint64_t SequenceUnwrapper::next(std::uint32_t raw) noexcept {
  if (started_ && raw < last_) high_ += std::uint64_t{1} << 32;
  started_ = true;
  last_ = raw;
  return high_ | raw;
}

V4l2Camera::V4l2Camera(const config::CellConfig& cell, Clock& clock)
    : clock_(clock),
      cfg_(cell.camera.v4l2.value_or(config::V4l2CameraConfig{"/dev/video0", config::V4l2PixelFormat::grey})),
      sensor_w_(cell.camera.width_px),
      sensor_h_(cell.camera.height_px),
      buffer_count_(cell.camera.buffer_count) {}

V4l2Camera::~V4l2Camera() { close(); }

StartupStatus V4l2Camera::fail(const std::string& what) {
  close();
  return StartupStatus::failure("camera.v4l2: " + what);
}

void V4l2Camera::unmap() noexcept {
  for (Mapped& m : buffers_)
    if (m.start != nullptr && m.start != MAP_FAILED) ::munmap(m.start, m.length);
  buffers_.clear();
}

void V4l2Camera::close() noexcept {
  stop();
  if (fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
  }
  width_ = height_ = 0;
}

StartupStatus V4l2Camera::open(const CameraSettings& s) {
  close();
  settings_ = s;
  const std::string& dev = cfg_.device;
  if (s.hardware_trigger)
    return fail("camera.trigger hardware is not supported by the V4L2 backend (V4L2 has no standard trigger "
                "control; use camera.trigger: free_run, or an Aravis camera)");
  if (const std::string why = check_device_node(dev); !why.empty()) return fail(why);
  fd_ = ::open(dev.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) {
    const int e = errno;
    if (e == EACCES) return fail(dev + ": permission denied (the service user needs to be in group video)");
    if (e == ENODEV || e == ENXIO) return fail(dev + ": no such device (the driver has no device behind the node)");
    if (e == EBUSY) return fail(dev + ": device busy (another program is using the camera)");
    return fail(dev + ": cannot open: " + errno_text(e));
  }

  v4l2_capability cap{};
  if (xioctl(fd_, VIDIOC_QUERYCAP, &cap) != 0) {
    const int e = errno;
    return fail(dev + ": not a V4L2 device (VIDIOC_QUERYCAP: " + errno_text(e) + ")");
  }
  const std::uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  const std::string card(reinterpret_cast<const char*>(cap.card));
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
    const bool mplane = (caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE) != 0;
    return fail(dev + " ('" + card + "') is not a video capture device" +
                (mplane ? " (it is multi-planar capture only, which this backend does not support)"
                        : " (a camera often has a second node for metadata: try the other /dev/videoN)"));
  }
  if (!(caps & V4L2_CAP_STREAMING)) return fail(dev + " ('" + card + "') does not support streaming I/O (mmap)");

  // Format: the full sensor in the configured pixel format; the ROI is cropped in grab().
  raw_ = v4l2_raw_format(cfg_.pixel_format);
  const std::uint32_t want = fourcc_of(cfg_.pixel_format);
  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  fmt.fmt.pix.width = static_cast<std::uint32_t>(sensor_w_);
  fmt.fmt.pix.height = static_cast<std::uint32_t>(sensor_h_);
  fmt.fmt.pix.pixelformat = want;
  fmt.fmt.pix.field = V4L2_FIELD_NONE;
  if (xioctl(fd_, VIDIOC_S_FMT, &fmt) != 0) {
    const int e = errno;
    return fail(dev + ": cannot set the format " + fourcc_name(want) + " " + std::to_string(sensor_w_) + "x" +
                std::to_string(sensor_h_) + " (VIDIOC_S_FMT: " + errno_text(e) + ")");
  }
  std::vector<std::uint32_t> offered;
  for (std::uint32_t i = 0; i < 64; ++i) {
    v4l2_fmtdesc d{};
    d.index = i;
    d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(fd_, VIDIOC_ENUM_FMT, &d) != 0) break;
    offered.push_back(d.pixelformat);
  }
  if (const std::string why = format_mismatch(want, sensor_w_, sensor_h_, fmt.fmt.pix.pixelformat,
                                              static_cast<int>(fmt.fmt.pix.width),
                                              static_cast<int>(fmt.fmt.pix.height), offered);
      !why.empty())
    return fail(dev + ": " + why);
  const std::size_t min_stride = static_cast<std::size_t>(sensor_w_ * bytes_per_pixel(raw_));
  stride_ = fmt.fmt.pix.bytesperline >= min_stride ? fmt.fmt.pix.bytesperline : min_stride;
  image_bytes_ = raw_frame_bytes(raw_, sensor_w_, sensor_h_, stride_);
  if (s.roi_x_px < 0 || s.roi_y_px < 0 || s.roi_x_px + s.roi_width_px > sensor_w_ ||
      s.roi_y_px + s.roi_height_px > sensor_h_)
    return fail("the ROI (camera.roi) is outside the sensor");
  if (raw_ == RawFormat::yuyv && (s.roi_x_px % 2) != 0)
    return fail("camera.roi.x_px must be even with pixel format YUYV (pixels come in pairs)");

  // Frame rate (when the driver lets it be set): the driver picks the nearest it has.
  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (xioctl(fd_, VIDIOC_G_PARM, &parm) == 0 && (parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME)) {
    parm.parm.capture.timeperframe.numerator = 1000;
    parm.parm.capture.timeperframe.denominator = static_cast<std::uint32_t>(std::lround(s.frame_rate_hz * 1000));
    if (xioctl(fd_, VIDIOC_S_PARM, &parm) != 0) {
      const int e = errno;
      return fail(dev + ": cannot set the frame rate (VIDIOC_S_PARM: " + errno_text(e) + ")");
    }
    const auto& tpf = parm.parm.capture.timeperframe;
    if (tpf.numerator != 0) {
      const double got = static_cast<double>(tpf.denominator) / static_cast<double>(tpf.numerator);
      if (std::abs(got - s.frame_rate_hz) > 0.05 * s.frame_rate_hz) {
        char m[200];
        std::snprintf(m, sizeof m,
                      "the device runs at %g Hz, not camera.frame_rate_hz = %g Hz (`v4l2-ctl --list-formats-ext` "
                      "lists its rates)",
                      got, s.frame_rate_hz);
        return fail(dev + ": " + m);
      }
    }
  }

  // Exposure: manual, in the control's unit of 100 us, when the device has the controls.
  v4l2_control ctl{};
  ctl.id = V4L2_CID_EXPOSURE_AUTO;
  ctl.value = V4L2_EXPOSURE_MANUAL;
  const bool has_auto = xioctl(fd_, VIDIOC_S_CTRL, &ctl) == 0;
  ctl.id = V4L2_CID_EXPOSURE_ABSOLUTE;
  ctl.value = static_cast<std::int32_t>(std::lround(s.exposure_s * 1e4));
  if (ctl.value < 1) ctl.value = 1;
  exposure_control_ = xioctl(fd_, VIDIOC_S_CTRL, &ctl) == 0;
  if (!exposure_control_ && has_auto) {
    const int e = errno;
    return fail(dev + ": cannot set the exposure (V4L2_CID_EXPOSURE_ABSOLUTE: " + errno_text(e) + ")");
  }

  width_ = s.roi_width_px;
  height_ = s.roi_height_px;
  return StartupStatus::success();
}

StartupStatus V4l2Camera::start() {
  if (fd_ < 0) return StartupStatus::failure("camera.v4l2: start() before a successful open()");
  if (streaming_) return StartupStatus::success();
  const std::string& dev = cfg_.device;
  auto bad = [&](const std::string& what) {
    unmap();
    v4l2_requestbuffers none{};
    none.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    none.memory = V4L2_MEMORY_MMAP;
    xioctl(fd_, VIDIOC_REQBUFS, &none);
    return StartupStatus::failure("camera.v4l2: " + dev + ": " + what);
  };
  v4l2_requestbuffers req{};
  req.count = static_cast<std::uint32_t>(buffer_count_);
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  if (xioctl(fd_, VIDIOC_REQBUFS, &req) != 0) {
    const int e = errno;
    return bad("cannot allocate " + std::to_string(buffer_count_) + " mmap buffers (VIDIOC_REQBUFS: " + errno_text(e) +
               ")");
  }
  if (req.count < 2) return bad("the driver granted only " + std::to_string(req.count) + " buffer(s) (expected 2 or more)");
  buffers_.assign(req.count, Mapped{});
  for (std::uint32_t i = 0; i < req.count; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (xioctl(fd_, VIDIOC_QUERYBUF, &b) != 0) {
      const int e = errno;
      return bad("VIDIOC_QUERYBUF: " + errno_text(e));
    }
    void* p = ::mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, static_cast<off_t>(b.m.offset));
    if (p == MAP_FAILED) {
      const int e = errno;
      return bad("cannot mmap buffer " + std::to_string(i) + ": " + errno_text(e));
    }
    buffers_[i] = Mapped{p, b.length};
    if (xioctl(fd_, VIDIOC_QBUF, &b) != 0) {
      const int e = errno;
      return bad("VIDIOC_QBUF: " + errno_text(e));
    }
  }
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (xioctl(fd_, VIDIOC_STREAMON, &type) != 0) {
    const int e = errno;
    return bad("VIDIOC_STREAMON: " + errno_text(e));
  }
  seq_.reset();
  error_.clear();
  streaming_ = true;
  return StartupStatus::success();
}

void V4l2Camera::stop() noexcept {
  if (fd_ < 0) return;
  if (streaming_) {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    xioctl(fd_, VIDIOC_STREAMOFF, &type);
    streaming_ = false;
  }
  if (!buffers_.empty()) {
    unmap();
    v4l2_requestbuffers none{};
    none.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    none.memory = V4L2_MEMORY_MMAP;
    xioctl(fd_, VIDIOC_REQBUFS, &none);
  }
}

bool V4l2Camera::set_exposure(double exposure_s) noexcept {
  if (fd_ < 0 || !exposure_control_) {
    error_.set("v4l2: %s", fd_ < 0 ? "set_exposure before open()" : "the device has no V4L2_CID_EXPOSURE_ABSOLUTE");
    return false;
  }
  if (!(exposure_s > 0) || !std::isfinite(exposure_s)) {
    error_.set("v4l2: the exposure must be a positive number of seconds");
    return false;
  }
  v4l2_control ctl{};
  ctl.id = V4L2_CID_EXPOSURE_ABSOLUTE;
  ctl.value = static_cast<std::int32_t>(std::max(1L, std::lround(std::min(exposure_s, 1e4) * 1e4)));
  if (xioctl(fd_, VIDIOC_S_CTRL, &ctl) != 0) {
    const int e = errno;
    error_.set("v4l2: cannot set the exposure to %d x 100 us (V4L2_CID_EXPOSURE_ABSOLUTE: errno %d)", ctl.value, e);
    return false;
  }
  return true;
}

CameraStatus V4l2Camera::grab(double deadline_s, Image8& dst, FrameMeta& meta) noexcept {
  auto fail_with = [&](CameraStatus st) {
    meta.status = st;
    return st;
  };
  if (!streaming_) {
    error_.set("camera.v4l2: grab() while not streaming (before start() or after stop())");
    return fail_with(CameraStatus::not_streaming);
  }
  if (dst.width != width_ || dst.height != height_ || dst.empty()) {
    error_.set("camera.v4l2: the destination image is %dx%d, expected %dx%d", dst.width, dst.height, width_, height_);
    return fail_with(CameraStatus::error);
  }
  for (;;) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    if (xioctl(fd_, VIDIOC_DQBUF, &b) == 0) {
      const double cell_now = clock_.now_s();
      meta.sequence = seq_.next(b.sequence);
      if ((b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) {
        const double ts = static_cast<double>(b.timestamp.tv_sec) + static_cast<double>(b.timestamp.tv_usec) * 1e-6;
        meta.t_s = to_cell_time(cell_now, monotonic_s(), ts);
      } else {
        meta.t_s = cell_now;  // no driver time stamp on CLOCK_MONOTONIC: the time it was dequeued
      }
      CameraStatus result = CameraStatus::ok;
      if (b.index >= buffers_.size()) {
        error_.set("camera.v4l2: the driver returned buffer %u of %zu", b.index, buffers_.size());
        return fail_with(CameraStatus::error);
      }
      if (b.flags & V4L2_BUF_FLAG_ERROR) {
        error_.set("camera.v4l2: frame %llu flagged as corrupt by the driver (V4L2_BUF_FLAG_ERROR)",
                  static_cast<unsigned long long>(meta.sequence));
        result = CameraStatus::error;
      } else if (b.bytesused < image_bytes_) {
        error_.set("camera.v4l2: frame %llu incomplete: %u of %zu bytes", static_cast<unsigned long long>(meta.sequence),
                  b.bytesused, image_bytes_);
        result = CameraStatus::error;
      } else if (!convert_to_mono8(raw_, static_cast<const std::uint8_t*>(buffers_[b.index].start), b.bytesused,
                                   sensor_w_, sensor_h_, stride_, settings_.roi_x_px, settings_.roi_y_px, dst)) {
        error_.set("camera.v4l2: frame %llu cannot be converted", static_cast<unsigned long long>(meta.sequence));
        result = CameraStatus::error;
      }
      if (xioctl(fd_, VIDIOC_QBUF, &b) != 0 && result == CameraStatus::ok) {
        const int e = errno;
        error_.set("camera.v4l2: cannot queue the buffer again (VIDIOC_QBUF: %s)", std::strerror(e));
        result = e == ENODEV ? CameraStatus::disconnected : CameraStatus::error;
      }
      meta.status = result;
      return result;
    }
    const int e = errno;
    if (e == ENODEV) {
      error_.set("camera.v4l2: %s is gone (unplugged?)", cfg_.device.c_str());
      return fail_with(CameraStatus::disconnected);
    }
    if (e != EAGAIN) {
      error_.set("camera.v4l2: VIDIOC_DQBUF: %s", std::strerror(e));
      return fail_with(CameraStatus::error);
    }
    const double left = deadline_s - clock_.now_s();
    if (left <= 0) {
      error_.set("camera.v4l2: no frame before the deadline (free run at %g Hz)", settings_.frame_rate_hz);
      return fail_with(CameraStatus::timeout);
    }
    pollfd p{fd_, POLLIN, 0};
    const int ms = static_cast<int>(std::ceil(left * 1e3));
    const int r = ::poll(&p, 1, ms);
    if (r < 0 && errno != EINTR) {
      error_.set("camera.v4l2: poll: %s", std::strerror(errno));
      return fail_with(CameraStatus::error);
    }
    if (r > 0 && (p.revents & (POLLERR | POLLHUP | POLLNVAL)) && !(p.revents & POLLIN)) {
      error_.set("camera.v4l2: %s reported an error or hang-up (unplugged?)", cfg_.device.c_str());
      return fail_with((p.revents & POLLHUP) ? CameraStatus::disconnected : CameraStatus::error);
    }
  }
}

std::unique_ptr<Camera> make_v4l2_camera(const config::CellConfig& cell, Clock& clock, std::string& error) {
  if (cell.camera.v4l2 && cell.camera.v4l2->device.empty()) {
    error = "camera.v4l2.device is empty (expected a device node such as /dev/video0)";
    return nullptr;
  }
  return std::make_unique<V4l2Camera>(cell, clock);
}

}  // namespace seamtrack::hal
