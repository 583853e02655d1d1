// Cell configuration loader: YAML -> CellConfig, with every error of a file reported at once.
//
// Every key is read through a MapReader (schema_reader.hpp) over cell_config_schema(), the
// table of schema.cpp that documented_keys() lists: it looks the key up (type, range,
// default, unit), converts the value to internal units, records which keys of the mapping it
// consumed and, at finish(), reports the keys it did not consume as unknown. So the loader
// accepts exactly the documented keys.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/config/schema_reader.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <initializer_list>
#include <optional>
#include <string>
#include <utility>

namespace seamtrack::config {

// ---------------------------------------------------------------------------------------
// Enumeration names.

const char* to_string(CameraBackend v) {
  switch (v) {
    case CameraBackend::sim: return "sim";
    case CameraBackend::aravis: return "aravis";
    case CameraBackend::v4l2: return "v4l2";
  }
  return "?";
}
const char* to_string(TriggerMode v) {
  switch (v) {
    case TriggerMode::free_run: return "free_run";
    case TriggerMode::hardware: return "hardware";
  }
  return "?";
}
const char* to_string(AravisPixelFormat v) {
  switch (v) {
    case AravisPixelFormat::mono8: return "Mono8";
    case AravisPixelFormat::mono10: return "Mono10";
    case AravisPixelFormat::mono12: return "Mono12";
    case AravisPixelFormat::mono16: return "Mono16";
  }
  return "?";
}
const char* to_string(AravisInterfaces v) {
  switch (v) {
    case AravisInterfaces::any: return "any";
    case AravisInterfaces::gige: return "gige";
    case AravisInterfaces::usb3: return "usb3";
    case AravisInterfaces::fake: return "fake";
  }
  return "?";
}

const char* to_string(V4l2PixelFormat v) {
  switch (v) {
    case V4l2PixelFormat::grey: return "GREY";
    case V4l2PixelFormat::y10: return "Y10";
    case V4l2PixelFormat::y12: return "Y12";
    case V4l2PixelFormat::y16: return "Y16";
    case V4l2PixelFormat::yuyv: return "YUYV";
  }
  return "?";
}
const char* to_string(DistortionModel v) {
  switch (v) {
    case DistortionModel::none: return "none";
    case DistortionModel::brown: return "brown";
    case DistortionModel::division: return "division";
  }
  return "?";
}
const char* to_string(JointType v) {
  switch (v) {
    case JointType::v_groove: return "v_groove";
    case JointType::fillet: return "fillet";
    case JointType::lap: return "lap";
    case JointType::butt: return "butt";
  }
  return "?";
}
const char* to_string(DeeperDirection v) {
  switch (v) {
    case DeeperDirection::automatic: return "auto";
    case DeeperDirection::down: return "down";
    case DeeperDirection::up: return "up";
  }
  return "?";
}
const char* to_string(ExtractionMethod v) {
  switch (v) {
    case ExtractionMethod::barycentre: return "barycentre";
    case ExtractionMethod::steger: return "steger";
  }
  return "?";
}
const char* to_string(RobotBackend v) {
  switch (v) {
    case RobotBackend::sim: return "sim";
    case RobotBackend::tcp: return "tcp";
    case RobotBackend::modbus: return "modbus";
  }
  return "?";
}
const char* to_string(TcpDialect v) {
  switch (v) {
    case TcpDialect::ur: return "ur";
    case TcpDialect::generic: return "generic";
  }
  return "?";
}
const char* to_string(WelderBackend v) {
  switch (v) {
    case WelderBackend::sim: return "sim";
    case WelderBackend::modbus: return "modbus";
    case WelderBackend::socketcan: return "socketcan";
    case WelderBackend::robot_io: return "robot_io";
  }
  return "?";
}
const char* to_string(RealtimePolicy v) {
  switch (v) {
    case RealtimePolicy::warn: return "warn";
    case RealtimePolicy::enforce: return "enforce";
  }
  return "?";
}
const char* to_string(LogLevel v) {
  switch (v) {
    case LogLevel::trace: return "trace";
    case LogLevel::debug: return "debug";
    case LogLevel::info: return "info";
    case LogLevel::warn: return "warn";
    case LogLevel::error: return "error";
    case LogLevel::critical: return "critical";
    case LogLevel::off: return "off";
  }
  return "?";
}

const char* to_string(ModbusValueType v) {
  switch (v) {
    case ModbusValueType::float32: return "float32";
    case ModbusValueType::int32: return "int32";
    case ModbusValueType::int16: return "int16";
  }
  return "?";
}
const char* to_string(ModbusWordOrder v) {
  switch (v) {
    case ModbusWordOrder::high_first: return "high_first";
    case ModbusWordOrder::low_first: return "low_first";
  }
  return "?";
}
const char* to_string(ModbusOrientation v) {
  switch (v) {
    case ModbusOrientation::rpy: return "rpy";
    case ModbusOrientation::rotation_vector: return "rotation_vector";
  }
  return "?";
}

std::optional<double> default_groove_angle_deg(JointType t) {
  switch (t) {
    case JointType::v_groove: return 60.0;
    case JointType::fillet: return 90.0;
    case JointType::lap:
    case JointType::butt: return std::nullopt;
  }
  return std::nullopt;
}

std::string ConfigError::to_string() const {
  std::string s = file;
  // Appended piece by piece: ":" + std::to_string(line) trips GCC 12's -Wrestrict false
  // positive at -O3.
  if (line > 0) {
    s += ':';
    s += std::to_string(line);
  }
  s += ": ";
  if (!key_path.empty()) {
    s += key_path;
    s += ": ";
  }
  s += message;
  return s;
}

namespace {

constexpr double kPi = 3.14159265358979323846;

bool valid_name(const std::string& n, std::size_t max_len) {
  if (n.empty() || n.size() > max_len) return false;
  return std::all_of(n.begin(), n.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '.' || c == '-' || c == '_';
  });
}

// "01 00 2a" -> {0x01, 0x00, 0x2a}: 1 to 8 bytes of one or two hex digits each.
bool parse_hex_bytes(const std::string& text, std::vector<std::uint8_t>& out) {
  out.clear();
  std::size_t i = 0;
  while (i < text.size()) {
    if (text[i] == ' ') {
      ++i;
      continue;
    }
    std::size_t j = i;
    unsigned value = 0;
    while (j < text.size() && j - i < 3 && std::isxdigit(static_cast<unsigned char>(text[j])) != 0) {
      const char ch = static_cast<char>(std::tolower(static_cast<unsigned char>(text[j])));
      value = value * 16u + static_cast<unsigned>(ch <= '9' ? ch - '0' : ch - 'a' + 10);
      ++j;
    }
    if (j == i || j - i > 2 || (j < text.size() && text[j] != ' ') || out.size() == 8) return false;
    out.push_back(static_cast<std::uint8_t>(value));
    i = j;
  }
  return !out.empty();
}

template <class T, class U>
void set(T& field, const std::optional<U>& v) {
  if (v) field = static_cast<T>(*v);
}

class Loader {
 public:
  Loader(Context& ctx, const std::string& file_name) : ctx_(&ctx), file_name_(file_name) {}

  CellConfig run(MapReader& root) {
    CellConfig c;
    section(root, "cell", [&](MapReader& r) { read_cell(r, c.cell); });
    section(root, "camera", [&](MapReader& r) { read_camera(r, c.camera); });
    section(root, "calibration", [&](MapReader& r) { read_calibration(r, c.calibration); });
    section(root, "joint", [&](MapReader& r) { read_joint(r, c.joint); });
    section(root, "tracking", [&](MapReader& r) { read_tracking(r, c.tracking); });
    section(root, "robot", [&](MapReader& r) { read_robot(r, c.robot); });
    section(root, "welder", [&](MapReader& r) { read_welder(r, c.welder); });
    section(root, "safety", [&](MapReader& r) { read_safety(r, c.safety); });
    section(root, "realtime", [&](MapReader& r) { read_realtime(r, c.realtime); });
    section(root, "logging", [&](MapReader& r) { read_logging(r, c.logging); });
    section(root, "control", [&](MapReader& r) { read_control(r, c.control); });
    root.finish();
    cross_checks(c);
    return c;
  }

 private:
  template <class F>
  void section(MapReader& parent, std::string_view key, F&& read) {
    auto r = parent.mapping(key);
    if (!r) return;
    read(*r);
    r->finish();
  }

  /// A backend sub-mapping: read when present or when its backend is selected.
  template <class F>
  void backend_section(MapReader& parent, std::string_view key, bool selected, F&& read) {
    auto r = parent.mapping(key);
    if (!r) return;
    if (!r->present()) {
      if (!selected) return;
      const KeyDoc* d = ctx_->schema().find(r->schema_path());
      if (d && !d->required_when.empty()) {
        ctx_->error(parent.line(), r->path(),
                    "missing required key (expected a mapping, required when " + d->required_when +
                        ")");
        return;
      }
    }
    read(*r);
    r->finish();
  }

  void read_cell(MapReader& r, CellInfo& c) {
    if (auto name = r.text("name")) {
      if (valid_name(*name, 64))
        c.name = *name;
      else
        r.error("name", quote(*name) +
                            " is not a valid cell name (expected at most 64 letters, digits, '-', "
                            "'_' or '.')");
    }
    set(c.description, r.text("description"));
  }

  void read_camera(MapReader& r, CameraConfig& c) {
    const auto backend = r.choice("backend", all_camera_backends);
    set(c.backend, backend);
    const auto width = r.integer("width_px");
    const auto height = r.integer("height_px");
    set(c.width_px, width);
    set(c.height_px, height);

    c.roi = Roi{0, 0, c.width_px, c.height_px};
    // No roi mapping: the full sensor (its width and height are required once it is given).
    if (auto rr = r.mapping("roi"); rr && rr->present()) {
      const auto x = rr->integer("x_px");
      const auto y = rr->integer("y_px");
      const auto w = rr->integer("width_px");
      const auto h = rr->integer("height_px");
      set(c.roi.x_px, x);
      set(c.roi.y_px, y);
      set(c.roi.width_px, w);
      set(c.roi.height_px, h);
      if (x && w && width && *x + *w > *width)
        rr->error("width_px", "x_px + width_px = " + std::to_string(*x + *w) +
                                  " is outside the sensor (expected at most camera.width_px = " +
                                  std::to_string(*width) + ")");
      if (y && h && height && *y + *h > *height)
        rr->error("height_px", "y_px + height_px = " + std::to_string(*y + *h) +
                                   " is outside the sensor (expected at most camera.height_px = " +
                                   std::to_string(*height) + ")");
      rr->finish();
    }

    const auto exposure = r.number("exposure_us");
    set(c.exposure_s, exposure);
    set(c.gain_db, r.number("gain_db"));
    if (auto ar = r.mapping("auto_exposure"); ar && ar->present()) {
      set(c.auto_exposure.enabled, ar->boolean("enabled"));
      const auto lo = ar->number("min_exposure_us");
      set(c.auto_exposure.min_exposure_s, lo);
      set(c.auto_exposure.target_gray, ar->number("target_gray"));
      const double hi = exposure ? *exposure : c.exposure_s;
      if (lo && *lo > hi)
        ar->error("min_exposure_us", format_short(*lo * 1e6) + " us is longer than camera.exposure_us = " +
                                         format_short(hi * 1e6) + " us (expected at most that)");
      ar->finish();
    }
    const auto rate = r.number("frame_rate_hz");
    set(c.frame_rate_hz, rate);
    const auto timeout = r.number("frame_timeout_ms");
    set(c.frame_timeout_s, timeout);
    if (rate && timeout && *timeout <= 1.0 / *rate)
      r.error("frame_timeout_ms",
              format_short(*timeout * 1e3) + " ms is not longer than one frame period (expected "
              "more than 1000 / frame_rate_hz = " + format_short(1e3 / *rate) + " ms)");
    set(c.trigger, r.choice("trigger", all_trigger_modes));
    set(c.buffer_count, r.integer("buffer_count"));

    backend_section(r, "sim", backend == CameraBackend::sim, [&](MapReader& s) {
      SimCameraConfig v;
      set(v.stripe_width_px, s.number("stripe_width_px"));
      // The one path that may be relative: to the folder of this file.
      set(v.scenario, s.file_path("scenario", std::filesystem::path(file_name_).parent_path().string()));
      c.sim = v;
    });
    backend_section(r, "aravis", backend == CameraBackend::aravis, [&](MapReader& s) {
      AravisCameraConfig v;
      set(v.device_id, s.text("device_id"));
      if (const auto ps = s.integer("packet_size_bytes")) {
        if (*ps != 0 && *ps < 576)
          s.error("packet_size_bytes",
                  std::to_string(*ps) + " is out of range (expected 0 (auto) or 576 … 16384)");
        else
          v.packet_size_bytes = *ps;
      }
      set(v.packet_resend, s.boolean("packet_resend"));
      set(v.pixel_format, s.choice("pixel_format", all_aravis_pixel_formats));
      set(v.interfaces, s.choice("interfaces", all_aravis_interfaces));
      set(v.packet_delay_s, s.number("packet_delay_us"));
      set(v.trigger_source, s.text("trigger_source"));
      c.aravis = v;
    });
    backend_section(r, "v4l2", backend == CameraBackend::v4l2, [&](MapReader& s) {
      V4l2CameraConfig v;
      set(v.device, s.text("device"));
      set(v.pixel_format, s.choice("pixel_format", all_v4l2_pixel_formats));
      c.v4l2 = v;
    });
  }

  void read_calibration(MapReader& r, CalibrationConfig& c) {
    if (auto k = r.mapping("intrinsics")) {
      set(c.intrinsics.fx_px, k->number("fx_px"));
      set(c.intrinsics.fy_px, k->number("fy_px"));
      set(c.intrinsics.cx_px, k->number("cx_px"));
      set(c.intrinsics.cy_px, k->number("cy_px"));
      k->finish();
    }

    if (auto d = r.mapping("distortion")) {
      const auto model = d->choice("model", all_distortion_models);
      Distortion& dist = c.distortion;
      dist.model = d->present() ? model.value_or(DistortionModel::brown) : DistortionModel::none;
      const char* brown_keys[] = {"k1", "k2", "p1", "p2", "k3"};
      double* brown_fields[] = {&dist.k1, &dist.k2, &dist.p1, &dist.p2, &dist.k3};
      for (std::size_t i = 0; i < 5; ++i) {
        set(*brown_fields[i], d->number(brown_keys[i]));
        if (model && *model != DistortionModel::brown && d->has(brown_keys[i]))
          d->error(brown_keys[i], std::string("does not apply to distortion model '") +
                                      to_string(*model) + "' (expected it only with model brown)");
      }
      set(dist.k, d->number("k"));
      if (model && *model != DistortionModel::division && d->has("k"))
        d->error("k", std::string("does not apply to distortion model '") + to_string(*model) +
                          "' (expected it only with model division)");
      d->finish();
    }

    if (auto p = r.mapping("laser_plane")) {
      const auto a = p->number("a");
      const auto b = p->number("b");
      const auto cc = p->number("c");
      const auto dd = p->number("d_mm");
      if (a && b && cc && dd) {
        if (const auto plane = LaserPlane::from_coefficients(*a, *b, *cc, *dd)) {
          c.laser_plane = *plane;
          if (std::abs(plane->d_mm) < 1.0)
            p->error("d_mm", "the plane passes " + format_short(std::abs(plane->d_mm)) +
                                 " mm from the camera centre (expected at least 1 mm once (a, b, "
                                 "c) is normalised)");
        } else {
          ctx_->error(p->line(), p->path(),
                      "the normal (a, b, c) = (" + format_short(*a) + ", " + format_short(*b) +
                          ", " + format_short(*cc) + ") is zero (expected a non-zero normal)");
        }
      }
      p->finish();
    }

    if (auto he = r.mapping("hand_eye")) {
      if (auto t = he->mapping("tool_T_camera")) {
        const auto xyz = t->vec3("xyz_mm");
        const auto rpy = t->vec3("rpy_deg");
        if (xyz && rpy) {
          c.tool_T_camera_xyzrpy = XyzRxRyRz{xyz->x(), xyz->y(), xyz->z(),
                                             rpy->x(), rpy->y(), rpy->z()};
          c.tool_T_camera = transform_from_xyzrpy(c.tool_T_camera_xyzrpy);
        }
        t->finish();
      }
      he->finish();
    }
  }

  void read_joint(MapReader& r, JointConfig& c) {
    const auto type = r.choice("type", all_joint_types);
    set(c.type, type);
    const auto angle = r.number("groove_angle_deg");
    if (type) {
      const auto def = default_groove_angle_deg(*type);
      if (!def) {
        if (r.has("groove_angle_deg"))
          r.error("groove_angle_deg", std::string("does not apply to joint type '") +
                                          to_string(*type) +
                                          "' (expected it only with v_groove or fillet)");
        c.groove_angle_rad = 0;
      } else {
        c.groove_angle_rad = angle.value_or(*def * kPi / 180.0);
      }
    }
    set(c.root_gap_mm, r.number("root_gap_mm"));
    set(c.thickness_mm, r.number("thickness_mm"));
    if (auto t = r.mapping("template")) {
      read_template(*t, type, c.tmpl);
      t->finish();
    }
  }

  /// joint.template: every key read (its type and range checked); a key given for a joint
  /// type it does not apply to is an error.
  void read_template(MapReader& r, std::optional<JointType> type, JointTemplate& c) {
    using J = JointType;
    // The joint types a key applies to, checked once the key is read.
    auto only = [&](std::string_view key, std::initializer_list<J> types) {
      if (!type || !r.has(key)) return;
      std::vector<std::string> names;
      bool applies = false;
      for (J j : types) {
        applies = applies || j == *type;
        names.emplace_back(to_string(j));
      }
      if (applies) return;
      std::string list;
      for (std::size_t i = 0; i < names.size(); ++i)
        list += (i == 0 ? "" : i + 1 == names.size() ? " or " : ", ") + names[i];
      r.error(key, std::string("does not apply to joint type '") + to_string(*type) + "' (expected it only with " +
                       list + ")");
    };
    set(c.deeper, r.choice("deeper", all_deeper_directions));
    only("deeper", {J::fillet, J::butt});
    const auto min_angle = r.number("min_angle_deg");
    set(c.min_angle_rad, min_angle);
    only("min_angle_deg", {J::v_groove, J::fillet});
    set(c.min_score_margin, r.number("min_score_margin"));
    only("min_score_margin", {J::fillet, J::butt});

    set(c.fillet_min_leg_px, r.number("fillet_min_leg_px"));
    only("fillet_min_leg_px", {J::fillet});
    const auto max_angle = r.number("fillet_max_angle_deg");
    set(c.fillet_max_angle_rad, max_angle);
    only("fillet_max_angle_deg", {J::fillet});
    set(c.fillet_max_step_px, r.number("fillet_max_step_px"));
    only("fillet_max_step_px", {J::fillet});
    set(c.fillet_max_round_px, r.number("fillet_max_round_px"));
    only("fillet_max_round_px", {J::fillet});
    if (type == J::fillet && min_angle && max_angle && *max_angle <= *min_angle)
      r.error(r.has("fillet_max_angle_deg") ? "fillet_max_angle_deg" : "min_angle_deg",
              "fillet_max_angle_deg = " + format_short(*max_angle * 180.0 / kPi) +
                  " deg is not above min_angle_deg = " + format_short(*min_angle * 180.0 / kPi) +
                  " deg (expected max > min)");

    const auto gap = r.number("butt_gap_px");
    const auto min_gap = r.number("butt_min_gap_px");
    const auto max_gap = r.number("butt_max_gap_px");
    set(c.butt_gap_px, gap);
    set(c.butt_min_gap_px, min_gap);
    set(c.butt_max_gap_px, max_gap);
    only("butt_gap_px", {J::butt});
    only("butt_min_gap_px", {J::butt});
    only("butt_max_gap_px", {J::butt});
    if (type == J::butt && min_gap && max_gap) {
      if (*max_gap < *min_gap)
        r.error(r.has("butt_max_gap_px") ? "butt_max_gap_px" : "butt_min_gap_px",
                "butt_max_gap_px = " + format_short(*max_gap) + " px is below butt_min_gap_px = " +
                    format_short(*min_gap) + " px (expected max >= min)");
      else if (gap && *gap != 0 && (*gap < *min_gap || *gap > *max_gap))
        r.error("butt_gap_px", format_short(*gap) + " px is outside the gaps the model accepts (expected 0 "
                               "(unknown) or butt_min_gap_px … butt_max_gap_px = " +
                                   format_short(*min_gap) + " … " + format_short(*max_gap) + ")");
    }
    set(c.butt_max_hilo_px, r.number("butt_max_hilo_px"));
    only("butt_max_hilo_px", {J::butt});

    set(c.lap_min_step_px, r.number("lap_min_step_px"));
    only("lap_min_step_px", {J::lap});
    set(c.lap_max_angle_rad, r.number("lap_max_angle_deg"));
    only("lap_max_angle_deg", {J::lap});

    set(c.v_groove_max_bevel_asymmetry_rad, r.number("v_groove_max_bevel_asymmetry_deg"));
    only("v_groove_max_bevel_asymmetry_deg", {J::v_groove});
  }

  void read_tracking(MapReader& r, TrackingConfig& c) {
    set(c.travel_speed_mm_s, r.number("travel_speed_mm_s"));
    set(c.look_ahead_mm, r.number("look_ahead_mm"));
    set(c.downsample_distance_mm, r.number("downsample_distance_mm"));
    set(c.pauta_window, r.integer("pauta_window"));
    set(c.pauta_k_sigma, r.number("pauta_k_sigma"));
    set(c.fit_neighbours, r.integer("fit_neighbours"));
    set(c.travel_angle_rad, r.number("travel_angle_deg"));
    set(c.work_angle_rad, r.number("work_angle_deg"));
    set(c.pitch_mm, r.number("pitch_mm"));
    set(c.control_rate_hz, r.number("control_rate_hz"));
    set(c.extraction, r.choice("extraction", all_extraction_methods));
  }

  void read_robot(MapReader& r, RobotConfig& c) {
    const auto backend = r.choice("backend", all_robot_backends);
    set(c.backend, backend);
    set(c.state_timeout_s, r.number("state_timeout_ms"));
    set(c.max_linear_speed_mm_s, r.number("max_linear_speed_mm_s"));
    set(c.max_angular_speed_rad_s, r.number("max_angular_speed_deg_s"));
    set(c.max_linear_accel_mm_s2, r.number("max_linear_accel_mm_s2"));
    if (auto w = r.mapping("workspace")) {
      const auto lo = w->vec3("min_mm");
      const auto hi = w->vec3("max_mm");
      set(c.workspace_min_mm, lo);
      set(c.workspace_max_mm, hi);
      if (lo && hi && !((lo->array() < hi->array()).all()))
        w->error("max_mm", "the upper corner is not above the lower corner in every axis "
                           "(expected max_mm > min_mm in x, y and z)");
      w->finish();
    }
    backend_section(r, "sim", backend == RobotBackend::sim, [&](MapReader& s) {
      SimRobotConfig v;
      set(v.lag_s, s.number("lag_ms"));
      set(v.dead_time_s, s.number("dead_time_ms"));
      set(v.state_rate_hz, s.number("state_rate_hz"));
      set(v.pose_noise_mm, s.number("pose_noise_mm"));
      c.sim = v;
    });
    backend_section(r, "tcp", backend == RobotBackend::tcp, [&](MapReader& s) {
      TcpRobotConfig v;
      set(v.host, s.text("host"));
      set(v.port, s.integer("port"));
      set(v.cycle_s, s.number("cycle_ms"));
      set(v.dialect, s.choice("dialect", all_tcp_dialects));
      v.state_port = s.integer("state_port");
      set(v.connect_timeout_s, s.number("connect_timeout_ms"));
      set(v.reconnect_min_s, s.number("reconnect_min_ms"));
      set(v.reconnect_max_s, s.number("reconnect_max_ms"));
      set(v.send_timeout_s, s.number("send_timeout_ms"));
      set(v.watchdog_s, s.number("watchdog_ms"));
      set(v.max_bad_messages, s.integer("max_bad_messages"));
      if (s.has("reconnect_max_ms") && v.reconnect_max_s < v.reconnect_min_s)
        s.error("reconnect_max_ms", "is below robot.tcp.reconnect_min_ms (expected max >= min)");
      if (s.has("watchdog_ms") && v.watchdog_s <= v.cycle_s)
        s.error("watchdog_ms", "is not above robot.tcp.cycle_ms (expected a watchdog longer than one cycle)");
      c.tcp = v;
    });
    backend_section(r, "modbus", backend == RobotBackend::modbus, [&](MapReader& s) {
      ModbusRobotConfig v;
      set(v.host, s.text("host"));
      set(v.port, s.integer("port"));
      set(v.unit_id, s.integer("unit_id"));
      read_modbus_timing(s, v.response_timeout_s, v.cycle_s, v.link_timeout_s, v.reconnect_min_s,
                         v.reconnect_max_s);
      const auto type = s.choice("value_type", all_modbus_value_types);
      set(v.value_type, type);
      set(v.word_order, s.choice("word_order", all_modbus_word_orders));
      set(v.byte_swap, s.boolean("byte_swap"));
      set(v.linear_scale, s.number("linear_scale"));
      set(v.angular_scale, s.number("angular_scale"));
      set(v.orientation, s.choice("orientation", all_modbus_orientations));
      const auto cmd = s.integer("command_register");
      const auto hb = s.integer("heartbeat_register");
      const auto pose = s.integer("pose_register");
      set(v.command_register, cmd);
      set(v.heartbeat_register, hb);
      set(v.pose_register, pose);
      v.fault_register = s.integer("fault_register");
      v.enable_coil = s.integer("enable_coil");
      // The holding-register blocks must not overlap and must fit below 65536.
      if (type && cmd && hb && pose) {
        const int w = *type == ModbusValueType::int16 ? 1 : 2;
        struct Block {
          const char* key;
          int first, count;
        };
        std::vector<Block> blocks{{"command_register", *cmd, 6 * w},
                                  {"heartbeat_register", *hb, 1},
                                  {"pose_register", *pose, 6 * w}};
        if (v.fault_register) blocks.push_back({"fault_register", *v.fault_register, 1});
        modbus_blocks(s, blocks.data(), blocks.size(), "holding registers");
      }
      c.modbus = v;
    });
  }

  void read_welder(MapReader& r, WelderConfig& c) {
    const auto backend = r.choice("backend", all_welder_backends);
    set(c.backend, backend);
    backend_section(r, "sim", backend == WelderBackend::sim, [&](MapReader& s) {
      SimWelderConfig v;
      set(v.arc_on_delay_s, s.number("arc_on_delay_ms"));
      set(v.arc_off_delay_s, s.number("arc_off_delay_ms"));
      c.sim = v;
    });
    backend_section(r, "modbus", backend == WelderBackend::modbus, [&](MapReader& s) {
      ModbusWelderConfig v;
      set(v.host, s.text("host"));
      set(v.port, s.integer("port"));
      set(v.unit_id, s.integer("unit_id"));
      set(v.arc_on_coil, s.integer("arc_on_coil"));
      v.arc_fault_input = s.integer("arc_fault_input");
      v.arc_established_input = s.integer("arc_established_input");
      v.heartbeat_register = s.integer("heartbeat_register");
      v.fault_register = s.integer("fault_register");
      read_modbus_timing(s, v.response_timeout_s, v.cycle_s, v.link_timeout_s, v.reconnect_min_s,
                         v.reconnect_max_s);
      if (v.arc_fault_input && v.arc_established_input &&
          *v.arc_fault_input == *v.arc_established_input)
        s.error("arc_established_input",
                std::to_string(*v.arc_established_input) +
                    " is also arc_fault_input (expected two different discrete inputs)");
      if (v.heartbeat_register && v.fault_register && *v.heartbeat_register == *v.fault_register)
        s.error("fault_register", std::to_string(*v.fault_register) +
                                      " is also heartbeat_register (expected two different "
                                      "holding registers)");
      c.modbus = v;
    });
    backend_section(r, "socketcan", backend == WelderBackend::socketcan, [&](MapReader& s) {
      SocketCanWelderConfig v;
      if (const auto itf = s.text("interface")) {
        if (valid_name(*itf, 15))
          v.interface = *itf;
        else
          s.error("interface", quote(*itf) +
                                   " is not a network interface name (expected at most 15 "
                                   "letters, digits, '-', '_' or '.', e.g. can0)");
      }
      const auto node = s.integer("node_id");
      set(v.node_id, node);
      const int n = node.value_or(0);
      v.command_id = s.integer("command_id").value_or(0x200 + n);
      v.heartbeat_id = s.integer("heartbeat_id").value_or(0x100 + n);
      v.status_id = s.integer("status_id").value_or(0x180 + n);
      for (auto [key, out] : {std::pair{"arc_on_data", &v.arc_on_data}, std::pair{"arc_off_data", &v.arc_off_data}}) {
        if (const auto text = s.text(key)) {
          if (!parse_hex_bytes(*text, *out))
            s.error(key, quote(*text) + " is not a CAN payload (expected 1 to 8 bytes in hex separated by "
                                        "spaces, e.g. \"01\" or \"01 00 2a\")");
        }
      }
      set(v.heartbeat_period_s, s.number("heartbeat_period_ms"));
      set(v.status_byte, s.integer("status_byte"));
      set(v.status_arc_bit, s.integer("status_arc_bit"));
      set(v.status_fault_bit, s.integer("status_fault_bit"));
      set(v.status_timeout_s, s.number("status_timeout_ms"));
      if (v.status_arc_bit == v.status_fault_bit)
        s.error("status_fault_bit", "is the same bit as status_arc_bit (expected two different bits)");
      const int ids[] = {v.command_id, v.heartbeat_id, v.status_id};
      if (ids[0] == ids[1] || ids[0] == ids[2] || ids[1] == ids[2])
        s.error("status_id", "command_id " + std::to_string(ids[0]) + ", heartbeat_id " + std::to_string(ids[1]) +
                                 " and status_id " + std::to_string(ids[2]) + " must all differ");
      c.socketcan = v;
    });
    backend_section(r, "robot_io", backend == WelderBackend::robot_io, [&](MapReader& s) {
      RobotIoWelderConfig v;
      set(v.arc_on_output, s.integer("arc_on_output"));
      v.arc_fault_input = s.integer("arc_fault_input");
      c.robot_io = v;
    });
  }

  /// The timing keys shared by robot.modbus and welder.modbus, with their checks.
  static void read_modbus_timing(MapReader& s, double& response_s, double& cycle_s, double& link_s,
                                 double& reconnect_min_s, double& reconnect_max_s) {
    const auto resp = s.number("response_timeout_ms");
    const auto cyc = s.number("cycle_ms");
    const auto link = s.number("link_timeout_ms");
    const auto rmin = s.number("reconnect_min_ms");
    const auto rmax = s.number("reconnect_max_ms");
    set(response_s, resp);
    set(cycle_s, cyc);
    set(link_s, link);
    set(reconnect_min_s, rmin);
    set(reconnect_max_s, rmax);
    if (link && cyc && *link <= *cyc)
      s.error("link_timeout_ms", format_short(*link * 1e3) +
                                     " ms is not longer than one cycle (expected more than "
                                     "cycle_ms = " + format_short(*cyc * 1e3) + " ms)");
    else if (link && resp && *link <= *resp)
      s.error("link_timeout_ms", format_short(*link * 1e3) +
                                     " ms is not longer than one response timeout (expected "
                                     "more than response_timeout_ms = " +
                                     format_short(*resp * 1e3) + " ms)");
    if (rmin && rmax && *rmax < *rmin)
      s.error("reconnect_max_ms", format_short(*rmax * 1e3) +
                                      " ms is shorter than reconnect_min_ms = " +
                                      format_short(*rmin * 1e3) + " ms (expected at least that)");
  }

  /// Register blocks of one Modbus table: each inside 0 … 65535, none overlapping another.
  template <class B>
  static void modbus_blocks(MapReader& s, const B* b, std::size_t n, const char* table) {
    auto range = [](const B& x) {
      return std::to_string(x.first) + (x.count > 1 ? " … " + std::to_string(x.first + x.count - 1) : "");
    };
    for (std::size_t i = 0; i < n; ++i) {
      if (b[i].first + b[i].count > 65536) {
        s.error(b[i].key, std::string(table) + " " + range(b[i]) +
                              " run past 65535 (expected the block to end at 65535 or before)");
        continue;
      }
      for (std::size_t j = 0; j < i; ++j) {
        if (b[i].first < b[j].first + b[j].count && b[j].first < b[i].first + b[i].count)
          s.error(b[i].key, std::string(table) + " " + range(b[i]) + " overlap " + b[j].key +
                                " (" + range(b[j]) + "; expected separate register blocks)");
      }
    }
  }

  void read_safety(MapReader& r, SafetyConfig& c) {
    set(c.camera_timeout_s, r.number("camera_timeout_ms"));
    if (r.has("max_invalid_frames"))
      r.error("max_invalid_frames",
              "is now safety.max_invalid_ms, a time: the frames of that many ms at the camera's rate "
              "(10 frames at 30 frames/s = 333 ms)");
    set(c.max_invalid_s, r.number("max_invalid_ms"));
    set(c.max_deviation_mm, r.number("max_deviation_mm"));
    set(c.max_deviation_rad, r.number("max_deviation_deg"));
    set(c.robot_state_timeout_s, r.number("robot_state_timeout_ms"));
    set(c.heartbeat_timeout_s, r.number("heartbeat_timeout_ms"));
    set(c.flight_recorder_cycles, r.integer("flight_recorder_cycles"));
  }

  void read_realtime(MapReader& r, RealtimeConfig& c) {
    set(c.policy, r.choice("policy", all_realtime_policies));
    set(c.lock_memory, r.boolean("lock_memory"));
    if (auto th = r.mapping("threads")) {
      const std::pair<const char*, ThreadConfig*> threads[] = {
          {"capture", &c.capture}, {"extraction", &c.extraction}, {"planner", &c.planner},
          {"motion", &c.motion},   {"supervisor", &c.supervisor}};
      for (const auto& [name, cfg] : threads) {
        if (auto t = th->mapping(name)) {
          set(cfg->priority, t->integer("priority"));
          set(cfg->cpu, t->integer("cpu"));
          t->finish();
        }
      }
      th->finish();
    }
  }

  void read_logging(MapReader& r, LoggingConfig& c) {
    set(c.level, r.choice("level", all_log_levels));
    set(c.rate_limit_s, r.number("rate_limit_ms"));
    set(c.queue_size, r.integer("queue_size"));
    c.file = r.text("file");
  }

  void read_control(MapReader& r, ControlConfig& c) {
    if (const auto p = r.text("socket_path")) {
      if (p->size() >= 108)
        r.error("socket_path", "is " + std::to_string(p->size()) +
                                   " bytes long (expected a path shorter than 108 bytes, the "
                                   "limit of a Unix socket address)");
      else
        c.socket_path = *p;
    }
  }

  /// Checks across keys: reported at the second key, only when both values are valid.
  void cross_checks(const CellConfig& c) {
    Context& x = *ctx_;
    // A defaulted key has no line: fall back to its section's.
    auto at = [&](const std::string& path) { return x.line_or_parent(path); };

    if (x.good({"calibration.intrinsics.cx_px", "camera.width_px"}) &&
        c.calibration.intrinsics.cx_px > c.camera.width_px)
      x.error(at("calibration.intrinsics.cx_px"), "calibration.intrinsics.cx_px",
              format_number(c.calibration.intrinsics.cx_px) +
                  " is outside the sensor (expected 0 … camera.width_px = " +
                  std::to_string(c.camera.width_px) + ")");
    if (x.good({"calibration.intrinsics.cy_px", "camera.height_px"}) &&
        c.calibration.intrinsics.cy_px > c.camera.height_px)
      x.error(at("calibration.intrinsics.cy_px"), "calibration.intrinsics.cy_px",
              format_number(c.calibration.intrinsics.cy_px) +
                  " is outside the sensor (expected 0 … camera.height_px = " +
                  std::to_string(c.camera.height_px) + ")");

    if (x.good({"tracking.travel_speed_mm_s", "robot.max_linear_speed_mm_s"}) &&
        c.tracking.travel_speed_mm_s > c.robot.max_linear_speed_mm_s)
      x.error(at("tracking.travel_speed_mm_s"), "tracking.travel_speed_mm_s",
              format_number(c.tracking.travel_speed_mm_s) +
                  " mm/s is faster than the robot may move (expected at most "
                  "robot.max_linear_speed_mm_s = " +
                  format_number(c.robot.max_linear_speed_mm_s) + ")");

    if (x.good({"safety.camera_timeout_ms", "camera.frame_rate_hz"}) &&
        c.safety.camera_timeout_s <= 1.0 / c.camera.frame_rate_hz)
      x.error(at("safety.camera_timeout_ms"), "safety.camera_timeout_ms",
              format_short(c.safety.camera_timeout_s * 1e3) +
                  " ms is not longer than one frame period (expected more than 1000 / "
                  "camera.frame_rate_hz = " +
                  format_short(1e3 / c.camera.frame_rate_hz) + " ms)");

    // The robot's state period, when the backend states it.
    std::optional<double> period_s;
    std::string period_what;
    if (c.robot.backend == RobotBackend::sim && c.robot.sim &&
        x.good({"robot.backend", "robot.sim.state_rate_hz"})) {
      period_s = 1.0 / c.robot.sim->state_rate_hz;
      period_what = "1000 / robot.sim.state_rate_hz";
    } else if (c.robot.backend == RobotBackend::tcp && c.robot.tcp &&
               x.good({"robot.backend", "robot.tcp.cycle_ms"})) {
      period_s = c.robot.tcp->cycle_s;
      period_what = "robot.tcp.cycle_ms";
    }
    if (period_s && x.good({"safety.robot_state_timeout_ms"}) &&
        c.safety.robot_state_timeout_s <= *period_s)
      x.error(at("safety.robot_state_timeout_ms"), "safety.robot_state_timeout_ms",
              format_short(c.safety.robot_state_timeout_s * 1e3) +
                  " ms is not longer than one robot state period (expected more than " +
                  period_what + " = " + format_short(*period_s * 1e3) + " ms)");
    if (period_s && x.good({"robot.state_timeout_ms"}) && c.robot.state_timeout_s <= *period_s)
      x.error(at("robot.state_timeout_ms"), "robot.state_timeout_ms",
              format_short(c.robot.state_timeout_s * 1e3) +
                  " ms is not longer than one robot state period (expected more than " +
                  period_what + " = " + format_short(*period_s * 1e3) + " ms)");
  }

  Context* ctx_;
  std::string file_name_;
};

}  // namespace

// ---------------------------------------------------------------------------------------

LoadResult parse_cell_config(const std::string& yaml_text, const std::string& file_name) {
  LoadResult result;
  CellConfig config;
  result.errors =
      read_document(cell_config_schema(), yaml_text, file_name, [&](MapReader& root) {
        Loader loader(root.context(), file_name);
        config = loader.run(root);
      });
  if (result.errors.empty()) {
    config.source_file = file_name;
    result.config = std::move(config);
  }
  return result;
}

LoadResult load_cell_config(const std::string& path) {
  return load_text_file<LoadResult>(path, cell_config_schema(),
                                    [&](const std::string& text) { return parse_cell_config(text, path); });
}

std::string summary(const CellConfig& c) {
  std::string s = "cell '" + c.cell.name + "': camera " + to_string(c.camera.backend) + " " +
                  std::to_string(c.camera.width_px) + "x" + std::to_string(c.camera.height_px);
  const Roi& r = c.camera.roi;
  if (r.x_px != 0 || r.y_px != 0 || r.width_px != c.camera.width_px ||
      r.height_px != c.camera.height_px)
    s += " (ROI " + std::to_string(r.width_px) + "x" + std::to_string(r.height_px) + "+" +
         std::to_string(r.x_px) + "+" + std::to_string(r.y_px) + ")";
  s += " @ " + format_short(c.camera.frame_rate_hz) + " Hz, robot " + to_string(c.robot.backend) +
       ", welder " + to_string(c.welder.backend) + ", joint " + to_string(c.joint.type);
  return s;
}

std::optional<double> laser_look_ahead_mm(const CellConfig& cell, double standoff_mm) {
  if (!std::isfinite(standoff_mm)) return std::nullopt;
  const LaserPlane p = plane_in_base(cell.calibration.laser_plane, cell.calibration.tool_T_camera);
  return p.line_parameter(Vec3(0, 0, standoff_mm), Vec3::UnitX());
}

}  // namespace seamtrack::config
