// The Aravis camera backend. See aravis_camera.hpp and docs/hardware.md ("Aravis").
#include "aravis_camera.hpp"

#include "seamtrack/hal/backend_factories.hpp"

#include <arv.h>

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <ctime>
#include <memory>
#include <string>

namespace seamtrack::hal {

namespace {

ArvCamera* cam_of(void* p) { return static_cast<ArvCamera*>(p); }
ArvStream* stream_of(void* p) { return static_cast<ArvStream*>(p); }

/// A GError message, freed: "" when there is none.
std::string take(GError*& e) {
  if (e == nullptr) return {};
  std::string m = e->message ? e->message : "unknown error";
  g_clear_error(&e);
  return m;
}

std::string searched(config::AravisInterfaces i) {
  switch (i) {
    case config::AravisInterfaces::any: return "GigE Vision and USB3 Vision (camera.aravis.interfaces: any)";
    case config::AravisInterfaces::gige: return "GigE Vision only (camera.aravis.interfaces: gige)";
    case config::AravisInterfaces::usb3: return "USB3 Vision only (camera.aravis.interfaces: usb3)";
    case config::AravisInterfaces::fake:
      return "Aravis's Fake camera only (camera.aravis.interfaces: fake; its device id is Fake_1)";
  }
  return "?";
}

RawFormat raw_of(config::AravisPixelFormat f) {
  switch (f) {
    case config::AravisPixelFormat::mono8: return RawFormat::mono8;
    case config::AravisPixelFormat::mono10: return RawFormat::mono10;
    case config::AravisPixelFormat::mono12: return RawFormat::mono12;
    case config::AravisPixelFormat::mono16: return RawFormat::mono16;
  }
  return RawFormat::mono8;
}

ArvPixelFormat arv_format_of(config::AravisPixelFormat f) {
  switch (f) {
    case config::AravisPixelFormat::mono8: return ARV_PIXEL_FORMAT_MONO_8;
    case config::AravisPixelFormat::mono10: return ARV_PIXEL_FORMAT_MONO_10;
    case config::AravisPixelFormat::mono12: return ARV_PIXEL_FORMAT_MONO_12;
    case config::AravisPixelFormat::mono16: return ARV_PIXEL_FORMAT_MONO_16;
  }
  return ARV_PIXEL_FORMAT_MONO_8;
}

/// "a, b, c" of a NULL-free array Aravis returned (freed here).
std::string join_and_free(const char** v, guint n) {
  std::string s;
  for (guint i = 0; v != nullptr && i < n; ++i) s += (i ? ", " : "") + std::string(v[i] ? v[i] : "?");
  g_free(static_cast<gpointer>(v));
  return s.empty() ? "none" : s;
}

const char* status_text(ArvBufferStatus s) {
  switch (s) {
    case ARV_BUFFER_STATUS_SUCCESS: return "success";
    case ARV_BUFFER_STATUS_CLEARED: return "buffer cleared (never filled)";
    case ARV_BUFFER_STATUS_TIMEOUT: return "the frame's data stopped arriving (buffer timeout)";
    case ARV_BUFFER_STATUS_MISSING_PACKETS:
      return "packets missing (check packet size and MTU, the link's load, packet_resend)";
    case ARV_BUFFER_STATUS_WRONG_PACKET_ID: return "wrong packet id (corrupt stream)";
    case ARV_BUFFER_STATUS_SIZE_MISMATCH: return "the frame is larger than the buffer (payload changed?)";
    case ARV_BUFFER_STATUS_FILLING: return "the frame was still being filled";
    case ARV_BUFFER_STATUS_ABORTED: return "acquisition aborted";
    case ARV_BUFFER_STATUS_UNKNOWN: break;
  }
  return "unknown buffer status";
}

double realtime_s() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

void control_lost_cb(ArvDevice* /*device*/, gpointer self) {
  static_cast<AravisCamera*>(self)->on_control_lost();
}

bool is_gv_stream(ArvStream* s) {
  return g_type_is_a(G_TYPE_FROM_INSTANCE(s), arv_gv_stream_get_type()) != 0;
}

}  // namespace

void aravis_select_interfaces(config::AravisInterfaces which) {
  const bool gige = which == config::AravisInterfaces::any || which == config::AravisInterfaces::gige;
  const bool usb3 = which == config::AravisInterfaces::any || which == config::AravisInterfaces::usb3;
  const bool fake = which == config::AravisInterfaces::fake;
  // Disable first: at no point may GigE discovery be on when only the Fake camera is wanted.
  if (!gige) arv_disable_interface("GigEVision");
  if (!usb3) arv_disable_interface("USB3Vision");
  if (!fake) arv_disable_interface("Fake");
  if (gige) arv_enable_interface("GigEVision");
  if (usb3) arv_enable_interface("USB3Vision");
  if (fake) arv_enable_interface("Fake");
}

std::uint64_t FrameIdUnwrapper::next(std::uint64_t raw) noexcept {
  if (!started_) {
    started_ = true;
    last_raw_ = raw;
    base_ = 0;
    return raw;
  }
  if (raw < last_raw_) {
    // A 16-bit GigE Vision block id wrapped (ids 1 … 65535), or the device restarted its count.
    if (last_raw_ <= 65535 && last_raw_ > 65535 - 4096 && raw < 4096)
      base_ += 65535;
    else
      base_ += last_raw_;
  }
  last_raw_ = raw;
  return base_ + raw;
}

AravisCamera::AravisCamera(const config::CellConfig& cell, Clock& clock)
    : clock_(clock),
      cfg_(cell.camera.aravis.value_or(config::AravisCameraConfig{})),
      frame_timeout_s_(cell.camera.frame_timeout_s),
      buffer_count_(cell.camera.buffer_count) {}

AravisCamera::~AravisCamera() { close(); }

void* AravisCamera::native_device() const noexcept {
  return camera_ ? static_cast<void*>(arv_camera_get_device(cam_of(camera_))) : nullptr;
}

void AravisCamera::close() noexcept {
  stop();
  if (camera_) {
    if (control_lost_handler_ != 0) {
      g_signal_handler_disconnect(arv_camera_get_device(cam_of(camera_)), control_lost_handler_);
      control_lost_handler_ = 0;
    }
    g_object_unref(camera_);
    camera_ = nullptr;
  }
  width_ = height_ = 0;
}

StartupStatus AravisCamera::open(const CameraSettings& s) {
  close();
  settings_ = s;
  control_lost_.store(false, std::memory_order_release);
  const std::string id = cfg_.device_id;
  auto fail = [&](const std::string& what) {
    close();
    return StartupStatus::failure("camera.aravis: " + what);
  };
  if (id.empty()) return fail("camera.aravis.device_id is empty (expected the id `arv-tool-0.8` lists, or an IP address)");

  aravis_select_interfaces(cfg_.interfaces);
  GError* e = nullptr;
  ArvCamera* cam = arv_camera_new(id.c_str(), &e);
  if (cam == nullptr) {
    const std::string why = take(e);
    return fail("camera '" + id + "' not found (searched " + searched(cfg_.interfaces) + ")" +
                (why.empty() ? std::string() : ": " + why) +
                "; is it powered and connected, and does `arv-tool-0.8` list it?");
  }
  camera_ = cam;
  control_lost_handler_ = g_signal_connect_data(arv_camera_get_device(cam), "control-lost",
                                                reinterpret_cast<GCallback>(&control_lost_cb), this, nullptr,
                                                static_cast<GConnectFlags>(0));

  arv_camera_set_acquisition_mode(cam, ARV_ACQUISITION_MODE_CONTINUOUS, &e);
  if (e) return fail("cannot set AcquisitionMode Continuous: " + take(e));

  // Pixel format.
  const char* pf = config::to_string(cfg_.pixel_format);
  arv_camera_set_pixel_format(cam, arv_format_of(cfg_.pixel_format), &e);
  if (e) {
    const std::string why = take(e);
    guint n = 0;
    const char** v = arv_camera_dup_available_pixel_formats_as_strings(cam, &n, nullptr);
    const std::string offered = join_and_free(v, n);
    return fail(std::string("pixel format ") + pf + " (camera.aravis.pixel_format) is not supported by the camera: " +
                why + " (it offers: " + offered + ")");
  }
  raw_ = raw_of(cfg_.pixel_format);

  // Region of interest: the frames must be exactly the configured ROI (the calibration's pixel
  // coordinates depend on it), so a camera that rounds it is a start-up error.
  {
    gint sw = 0, sh = 0;
    arv_camera_get_sensor_size(cam, &sw, &sh, &e);
    if (e) return fail("cannot read the sensor size: " + take(e));
    if (s.roi_x_px < 0 || s.roi_y_px < 0 || s.roi_x_px + s.roi_width_px > sw || s.roi_y_px + s.roi_height_px > sh)
      return fail("the ROI " + std::to_string(s.roi_width_px) + "x" + std::to_string(s.roi_height_px) + " at (" +
                  std::to_string(s.roi_x_px) + ", " + std::to_string(s.roi_y_px) + ") (camera.roi) is outside the " +
                  "camera's sensor of " + std::to_string(sw) + "x" + std::to_string(sh) +
                  " (check camera.width_px and camera.height_px)");
  }
  arv_camera_set_region(cam, s.roi_x_px, s.roi_y_px, s.roi_width_px, s.roi_height_px, &e);
  if (e) {
    const std::string why = take(e);
    gint sw = 0, sh = 0;
    arv_camera_get_sensor_size(cam, &sw, &sh, nullptr);
    return fail("cannot set the ROI " + std::to_string(s.roi_width_px) + "x" + std::to_string(s.roi_height_px) +
                " at (" + std::to_string(s.roi_x_px) + ", " + std::to_string(s.roi_y_px) + ") (camera.roi): " + why +
                " (the camera's sensor is " + std::to_string(sw) + "x" + std::to_string(sh) + ")");
  }
  gint x = 0, y = 0, w = 0, h = 0;
  arv_camera_get_region(cam, &x, &y, &w, &h, &e);
  if (e) return fail("cannot read back the ROI: " + take(e));
  if (x != s.roi_x_px || y != s.roi_y_px || w != s.roi_width_px || h != s.roi_height_px) {
    gint wi = 1, hi = 1, xi = 1, yi = 1;
    wi = arv_camera_get_width_increment(cam, nullptr);
    hi = arv_camera_get_height_increment(cam, nullptr);
    xi = arv_camera_get_x_offset_increment(cam, nullptr);
    yi = arv_camera_get_y_offset_increment(cam, nullptr);
    return fail("the camera set the ROI to " + std::to_string(w) + "x" + std::to_string(h) + " at (" +
                std::to_string(x) + ", " + std::to_string(y) + ") instead of the configured " +
                std::to_string(s.roi_width_px) + "x" + std::to_string(s.roi_height_px) + " at (" +
                std::to_string(s.roi_x_px) + ", " + std::to_string(s.roi_y_px) +
                ") (camera.roi: use multiples of the camera's increments: width " + std::to_string(wi) +
                ", height " + std::to_string(hi) + ", x " + std::to_string(xi) + ", y " + std::to_string(yi) + ")");
  }

  // Exposure (manual).
  if (arv_camera_is_exposure_auto_available(cam, nullptr)) {
    arv_camera_set_exposure_time_auto(cam, ARV_AUTO_OFF, &e);
    if (e) return fail("cannot turn ExposureAuto off: " + take(e));
  }
  {
    const double us = s.exposure_s * 1e6;
    double lo = 0, hi = 0;
    arv_camera_get_exposure_time_bounds(cam, &lo, &hi, &e);
    if (e) return fail("the camera has no exposure time control: " + take(e));
    if (us < lo || us > hi) {
      char m[200];
      std::snprintf(m, sizeof m, "exposure %g us (camera.exposure_us) is outside the camera's range %g … %g us", us,
                    lo, hi);
      return fail(m);
    }
    arv_camera_set_exposure_time(cam, us, &e);
    if (e) return fail("cannot set the exposure time: " + take(e));
    exposure_lo_us_ = lo;
    exposure_hi_us_ = hi;
  }

  // Gain (GenICam Gain; in dB on most cameras: check the camera's documentation).
  if (arv_camera_is_gain_available(cam, nullptr)) {
    if (arv_camera_is_gain_auto_available(cam, nullptr)) {
      arv_camera_set_gain_auto(cam, ARV_AUTO_OFF, &e);
      if (e) return fail("cannot turn GainAuto off: " + take(e));
    }
    double lo = 0, hi = 0;
    arv_camera_get_gain_bounds(cam, &lo, &hi, &e);
    if (e) return fail("cannot read the gain range: " + take(e));
    if (s.gain_db < lo || s.gain_db > hi) {
      char m[200];
      std::snprintf(m, sizeof m, "gain %g dB (camera.gain_db) is outside the camera's range %g … %g", s.gain_db, lo,
                    hi);
      return fail(m);
    }
    arv_camera_set_gain(cam, s.gain_db, &e);
    if (e) return fail("cannot set the gain: " + take(e));
  } else if (s.gain_db != 0) {
    return fail("the camera has no Gain feature (expected camera.gain_db: 0)");
  }

  // Trigger and frame rate.
  if (s.hardware_trigger) {
    arv_camera_set_trigger(cam, cfg_.trigger_source.c_str(), &e);
    if (e) {
      const std::string why = take(e);
      guint n = 0;
      const char** v = arv_camera_dup_available_trigger_sources(cam, &n, nullptr);
      const std::string offered = join_and_free(v, n);
      return fail("cannot trigger frames from '" + cfg_.trigger_source + "' (camera.aravis.trigger_source): " + why +
                  " (the camera offers: " + offered + ")");
    }
  } else {
    arv_camera_clear_triggers(cam, &e);
    if (e) return fail("cannot switch the triggers off (free run): " + take(e));
    if (!arv_camera_is_frame_rate_available(cam, nullptr))
      return fail("the camera has no AcquisitionFrameRate feature: it cannot run free at camera.frame_rate_hz "
                  "(use camera.trigger: hardware)");
    double lo = 0, hi = 0;
    arv_camera_get_frame_rate_bounds(cam, &lo, &hi, &e);
    if (e) return fail("cannot read the frame rate range: " + take(e));
    if (s.frame_rate_hz < lo || s.frame_rate_hz > hi) {
      char m[220];
      std::snprintf(m, sizeof m,
                    "frame rate %g Hz (camera.frame_rate_hz) is outside the camera's range %g … %g Hz at this ROI "
                    "and exposure",
                    s.frame_rate_hz, lo, hi);
      return fail(m);
    }
    arv_camera_set_frame_rate(cam, s.frame_rate_hz, &e);
    if (e) return fail("cannot set the frame rate: " + take(e));
  }

  // GigE Vision transport.
  if (arv_camera_is_gv_device(cam)) {
    if (cfg_.packet_size_bytes == 0) {
      arv_camera_gv_auto_packet_size(cam, &e);
      if (e) return fail("packet size negotiation failed (camera.aravis.packet_size_bytes: 0): " + take(e));
    } else {
      arv_camera_gv_set_packet_size(cam, cfg_.packet_size_bytes, &e);
      if (e)
        return fail("cannot set the packet size " + std::to_string(cfg_.packet_size_bytes) +
                    " bytes (camera.aravis.packet_size_bytes; larger than the MTU?): " + take(e));
    }
    arv_camera_gv_set_packet_delay(cam, static_cast<gint64>(std::llround(cfg_.packet_delay_s * 1e9)), &e);
    if (e && cfg_.packet_delay_s > 0)
      return fail("cannot set the packet delay (camera.aravis.packet_delay_us): " + take(e));
    g_clear_error(&e);  // no GevSCPD on this camera and no delay asked: fine
  }

  payload_ = arv_camera_get_payload(cam, &e);
  if (e) return fail("cannot read the payload size: " + take(e));
  const std::size_t need = raw_frame_bytes(raw_, w, h, static_cast<std::size_t>(w * bytes_per_pixel(raw_)));
  if (payload_ < need)
    return fail("the camera's payload (" + std::to_string(payload_) + " bytes) is smaller than one " + pf + " frame of " +
                std::to_string(w) + "x" + std::to_string(h) + " (" + std::to_string(need) + " bytes)");
  width_ = w;
  height_ = h;
  return StartupStatus::success();
}

StartupStatus AravisCamera::start() {
  if (!camera_) return StartupStatus::failure("camera.aravis: start() before a successful open()");
  if (streaming_) return StartupStatus::success();
  ArvCamera* cam = cam_of(camera_);
  GError* e = nullptr;
  ArvStream* st = arv_camera_create_stream(cam, nullptr, nullptr, &e);
  if (st == nullptr) return StartupStatus::failure("camera.aravis: cannot create the stream: " + take(e));
  if (is_gv_stream(st)) {
    g_object_set(st, "packet-resend",
                 cfg_.packet_resend ? ARV_GV_STREAM_PACKET_RESEND_ALWAYS : ARV_GV_STREAM_PACKET_RESEND_NEVER, nullptr);
  }
  for (int i = 0; i < buffer_count_; ++i) arv_stream_push_buffer(st, arv_buffer_new(payload_, nullptr));
  stream_ = st;
  arv_camera_start_acquisition(cam, &e);
  if (e) {
    const std::string why = take(e);
    g_object_unref(stream_);
    stream_ = nullptr;
    return StartupStatus::failure("camera.aravis: cannot start the acquisition: " + why);
  }
  ids_.reset();
  error_.clear();
  streaming_ = true;
  return StartupStatus::success();
}

void AravisCamera::stop() noexcept {
  if (!stream_) return;
  streaming_ = false;
  if (camera_) arv_camera_stop_acquisition(cam_of(camera_), nullptr);
  g_object_unref(stream_);  // joins the stream thread and frees its buffers
  stream_ = nullptr;
}

void AravisCamera::pause_stream_for_test() noexcept {
  if (stream_) arv_stream_stop_thread(stream_of(stream_), FALSE);
}

void AravisCamera::resume_stream_for_test() noexcept {
  if (stream_) arv_stream_start_thread(stream_of(stream_));
}

void AravisCamera::emit_control_lost_for_test() noexcept {
  if (camera_) g_signal_emit_by_name(arv_camera_get_device(cam_of(camera_)), "control-lost");
}

bool AravisCamera::set_exposure(double exposure_s) noexcept {
  if (camera_ == nullptr) {
    error_.set("aravis: set_exposure before open()");
    return false;
  }
  if (!(exposure_s > 0) || !std::isfinite(exposure_s)) {
    error_.set("aravis: the exposure must be a positive number of seconds");
    return false;
  }
  const double us = std::clamp(exposure_s * 1e6, exposure_lo_us_, exposure_hi_us_);
  GError* e = nullptr;
  arv_camera_set_exposure_time(static_cast<ArvCamera*>(camera_), us, &e);
  if (e != nullptr) {
    error_.set("aravis: cannot set the exposure to %g us: %s", us, e->message);
    g_error_free(e);
    return false;
  }
  return true;
}

CameraStatus AravisCamera::grab(double deadline_s, Image8& dst, FrameMeta& meta) noexcept {
  auto fail = [&](CameraStatus st) {
    meta.status = st;
    return st;
  };
  if (!streaming_ || !stream_) {
    error_.set("camera.aravis: grab() while not streaming (before start() or after stop())");
    return fail(CameraStatus::not_streaming);
  }
  if (control_lost_.load(std::memory_order_acquire)) {
    error_.set("camera.aravis: control of camera '%s' lost (cable, power, or another application took it)",
              cfg_.device_id.c_str());
    return fail(CameraStatus::disconnected);
  }
  if (dst.width != width_ || dst.height != height_ || dst.empty()) {
    error_.set("camera.aravis: the destination image is %dx%d, expected %dx%d", dst.width, dst.height, width_,
              height_);
    return fail(CameraStatus::error);
  }
  const double left_s = deadline_s - clock_.now_s();
  ArvStream* st = stream_of(stream_);
  ArvBuffer* b = left_s > 0 ? arv_stream_timeout_pop_buffer(st, static_cast<guint64>(left_s * 1e6))
                            : arv_stream_try_pop_buffer(st);
  if (b == nullptr) {
    if (control_lost_.load(std::memory_order_acquire)) {
      error_.set("camera.aravis: control of camera '%s' lost (cable, power, or another application took it)",
                cfg_.device_id.c_str());
      return fail(CameraStatus::disconnected);
    }
    if (settings_.hardware_trigger)
      error_.set("camera.aravis: no frame before the deadline (%.1f ms; waiting for a trigger on %s)",
                left_s > 0 ? left_s * 1e3 : 0.0, cfg_.trigger_source.c_str());
    else
      error_.set("camera.aravis: no frame before the deadline (%.1f ms; free run at %g Hz)",
                left_s > 0 ? left_s * 1e3 : 0.0, settings_.frame_rate_hz);
    return fail(CameraStatus::timeout);
  }

  // The frame's time stamp: Aravis's system time stamp (CLOCK_REALTIME, ns, taken when the
  // frame began to arrive) mapped to the cell's clock through its age now.
  const double cell_now = clock_.now_s();
  const guint64 sys_ns = arv_buffer_get_system_timestamp(b);
  meta.t_s = sys_ns != 0 ? to_cell_time(cell_now, realtime_s(), static_cast<double>(sys_ns) * 1e-9) : cell_now;
  meta.sequence = ids_.next(arv_buffer_get_frame_id(b));

  CameraStatus result = CameraStatus::ok;
  const ArvBufferStatus bs = arv_buffer_get_status(b);
  if (bs != ARV_BUFFER_STATUS_SUCCESS) {
    error_.set("camera.aravis: frame %llu incomplete: %s", static_cast<unsigned long long>(meta.sequence),
              status_text(bs));
    result = CameraStatus::error;
  } else {
    const ArvBufferPayloadType pt = arv_buffer_get_payload_type(b);
    const int bw = arv_buffer_get_image_width(b), bh = arv_buffer_get_image_height(b);
    const ArvPixelFormat bpf = arv_buffer_get_image_pixel_format(b);
    if (pt != ARV_BUFFER_PAYLOAD_TYPE_IMAGE && pt != ARV_BUFFER_PAYLOAD_TYPE_EXTENDED_CHUNK_DATA) {
      error_.set("camera.aravis: frame %llu is not an image (payload type %d)",
                static_cast<unsigned long long>(meta.sequence), static_cast<int>(pt));
      result = CameraStatus::error;
    } else if (bw != width_ || bh != height_ || bpf != arv_format_of(cfg_.pixel_format)) {
      error_.set("camera.aravis: frame %llu is %dx%d in pixel format 0x%08x, expected %dx%d in %s",
                static_cast<unsigned long long>(meta.sequence), bw, bh, static_cast<unsigned>(bpf), width_, height_,
                config::to_string(cfg_.pixel_format));
      result = CameraStatus::error;
    } else {
      std::size_t size = 0;
      const auto* data = static_cast<const std::uint8_t*>(arv_buffer_get_image_data(b, &size));
      gint xpad = 0, ypad = 0;
      arv_buffer_get_image_padding(b, &xpad, &ypad);
      const std::size_t stride =
          static_cast<std::size_t>(width_ * bytes_per_pixel(raw_)) + static_cast<std::size_t>(xpad > 0 ? xpad : 0);
      if (!convert_to_mono8(raw_, data, size, width_, height_, stride, 0, 0, dst)) {
        error_.set("camera.aravis: frame %llu has %zu bytes, too few for %dx%d %s",
                  static_cast<unsigned long long>(meta.sequence), size, width_, height_,
                  config::to_string(cfg_.pixel_format));
        result = CameraStatus::error;
      }
    }
  }
  arv_stream_push_buffer(st, b);
  meta.status = result;
  return result;
}

std::unique_ptr<Camera> make_aravis_camera(const config::CellConfig& cell, Clock& clock, std::string& error) {
  if (!cell.camera.aravis) {
    error = "camera.aravis: the camera.aravis settings are missing";
    return nullptr;
  }
  if (cell.camera.aravis->device_id.empty()) {
    error = "camera.aravis.device_id is empty (expected the id `arv-tool-0.8` lists, or an IP address)";
    return nullptr;
  }
  return std::make_unique<AravisCamera>(cell, clock);
}

}  // namespace seamtrack::hal
