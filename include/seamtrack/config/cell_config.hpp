#pragma once
// Cell configuration: one YAML file per welding cell, loaded into typed structs and validated.
//
// Keys in the file carry their unit (frame_timeout_ms, groove_angle_deg, ...). The structs
// hold internal units: millimetres, seconds, radians (fields are named with their unit:
// frame_timeout_s, groove_angle_rad). Hz, dB, px and counts are kept as they are.
//
// Loading never throws for bad content: every problem of a file is reported at once as a
// ConfigError "file:line: key.path: what is wrong (expected ...)". documented_keys() lists
// every key the loader accepts, from the same table the loader reads with, so the
// documentation (docs/config.md) and the loader cannot drift apart.
#include "seamtrack/core/camera_model.hpp"
#include "seamtrack/core/pose.hpp"
#include "seamtrack/core/sensor_model.hpp"

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace seamtrack::config {

// ---------------------------------------------------------------------------------------
// Enumerations. Each has to_string() giving the spelling used in the YAML file and an
// all_* array of its values (the loader and documented_keys() both read the names from
// there).

enum class CameraBackend { sim, aravis, v4l2 };
enum class TriggerMode { free_run, hardware };
enum class AravisPixelFormat { mono8, mono10, mono12, mono16 };
/// Which Aravis interfaces are searched for camera.aravis.device_id: any = GigE Vision and
/// USB3 Vision (production); fake = only Aravis's in-process Fake camera (tests: nothing is
/// broadcast on the network).
enum class AravisInterfaces { any, gige, usb3, fake };
enum class V4l2PixelFormat { grey, y10, y12, y16, yuyv };
enum class JointType { v_groove, fillet, lap, butt };
/// joint.template.deeper: which image direction is farther from the sensor (auto: from the
/// sensor model, else both are tried).
enum class DeeperDirection { automatic, down, up };
enum class ExtractionMethod { barycentre, steger };
enum class RobotBackend { sim, tcp, modbus };
enum class TcpDialect { ur, generic };  // robot.tcp.dialect
enum class WelderBackend { sim, modbus, socketcan, robot_io };
enum class RealtimePolicy { warn, enforce };
enum class LogLevel { trace, debug, info, warn, error, critical, off };
// Modbus register encoding (robot.modbus): a value type, the order of the two registers of
// a 32-bit value, the orientation representation of the pose read back.
enum class ModbusValueType { float32, int32, int16 };
enum class ModbusWordOrder { high_first, low_first };
enum class ModbusOrientation { rpy, rotation_vector };

inline constexpr std::array all_camera_backends{CameraBackend::sim, CameraBackend::aravis,
                                                CameraBackend::v4l2};
inline constexpr std::array all_trigger_modes{TriggerMode::free_run, TriggerMode::hardware};
inline constexpr std::array all_aravis_pixel_formats{
    AravisPixelFormat::mono8, AravisPixelFormat::mono10, AravisPixelFormat::mono12,
    AravisPixelFormat::mono16};
inline constexpr std::array all_aravis_interfaces{AravisInterfaces::any, AravisInterfaces::gige,
                                                  AravisInterfaces::usb3, AravisInterfaces::fake};
inline constexpr std::array all_v4l2_pixel_formats{V4l2PixelFormat::grey, V4l2PixelFormat::y10,
                                                   V4l2PixelFormat::y12, V4l2PixelFormat::y16,
                                                   V4l2PixelFormat::yuyv};
inline constexpr std::array all_distortion_models{DistortionModel::brown,
                                                  DistortionModel::division,
                                                  DistortionModel::none};
inline constexpr std::array all_joint_types{JointType::v_groove, JointType::fillet, JointType::lap,
                                            JointType::butt};
inline constexpr std::array all_deeper_directions{DeeperDirection::automatic, DeeperDirection::down,
                                                  DeeperDirection::up};
inline constexpr std::array all_extraction_methods{ExtractionMethod::barycentre,
                                                   ExtractionMethod::steger};
inline constexpr std::array all_robot_backends{RobotBackend::sim, RobotBackend::tcp,
                                               RobotBackend::modbus};
inline constexpr std::array all_tcp_dialects{TcpDialect::ur, TcpDialect::generic};
inline constexpr std::array all_welder_backends{WelderBackend::sim, WelderBackend::modbus,
                                                WelderBackend::socketcan, WelderBackend::robot_io};
inline constexpr std::array all_realtime_policies{RealtimePolicy::warn, RealtimePolicy::enforce};
inline constexpr std::array all_modbus_value_types{ModbusValueType::float32, ModbusValueType::int32,
                                                  ModbusValueType::int16};
inline constexpr std::array all_modbus_word_orders{ModbusWordOrder::high_first, ModbusWordOrder::low_first};
inline constexpr std::array all_modbus_orientations{ModbusOrientation::rpy, ModbusOrientation::rotation_vector};
inline constexpr std::array all_log_levels{LogLevel::trace, LogLevel::debug,    LogLevel::info,
                                           LogLevel::warn,  LogLevel::error,    LogLevel::critical,
                                           LogLevel::off};

const char* to_string(CameraBackend v);
const char* to_string(TriggerMode v);
const char* to_string(AravisPixelFormat v);  // "Mono8" ...
const char* to_string(AravisInterfaces v);   // "any", "gige", "usb3", "fake"
const char* to_string(V4l2PixelFormat v);    // "GREY" ... (the V4L2 fourcc names)
const char* to_string(DistortionModel v);    // "brown", "division", "none"
const char* to_string(JointType v);
const char* to_string(DeeperDirection v);  // "auto", "down", "up"
const char* to_string(ExtractionMethod v);
const char* to_string(RobotBackend v);
const char* to_string(TcpDialect v);  // "ur", "generic"
const char* to_string(WelderBackend v);
const char* to_string(RealtimePolicy v);
const char* to_string(LogLevel v);  // spdlog's names: trace debug info warn error critical off
const char* to_string(ModbusValueType v);    // "float32", "int32", "int16"
const char* to_string(ModbusWordOrder v);    // "high_first", "low_first"
const char* to_string(ModbusOrientation v);  // "rpy", "rotation_vector"

/// Default included groove angle in degrees when joint.groove_angle_deg is not given:
/// 60 for v_groove, 90 for fillet; nullopt for joint types without a groove angle.
std::optional<double> default_groove_angle_deg(JointType t);

// ---------------------------------------------------------------------------------------
// The configuration. Every field is filled by the loader (defaults are those of
// documented_keys()); the member initializers here are only neutral placeholders.

struct CellInfo {
  std::string name;         // letters, digits, '-', '_', '.'
  std::string description;  // free text, may be empty
};

struct Roi {
  int x_px = 0, y_px = 0, width_px = 0, height_px = 0;
};

struct SimCameraConfig {
  double stripe_width_px = 0;  // full width at half maximum of the rendered stripe
  // Scenario the daemon's simulated cell runs (camera.sim.scenario): absolute and
  // normalised (a relative path in the file is resolved against the file's folder);
  // empty = none.
  std::string scenario;
};

struct AravisCameraConfig {
  std::string device_id;      // Aravis device id (e.g. "Basler-21234567") or IP address
  int packet_size_bytes = 0;  // GigE Vision stream packet size; 0 = negotiate automatically
  bool packet_resend = true;
  AravisPixelFormat pixel_format = AravisPixelFormat::mono8;
  AravisInterfaces interfaces = AravisInterfaces::any;  // where device_id is looked for
  double packet_delay_s = 0;        // GigE Vision inter-packet delay (GevSCPD)
  std::string trigger_source;      // camera.trigger hardware: the GenICam TriggerSource
};

struct V4l2CameraConfig {
  std::string device;  // e.g. /dev/video0
  V4l2PixelFormat pixel_format = V4l2PixelFormat::grey;
};

struct CameraConfig {
  CameraBackend backend = CameraBackend::sim;
  int width_px = 0, height_px = 0;  // sensor resolution
  Roi roi{};                        // always set; the full sensor when the file has none
  double exposure_s = 0;  // the exposure opened with; auto-exposure's longest
  double gain_db = 0;
  /// camera.auto_exposure (docs/hardware.md "Auto-exposure").
  struct AutoExposure {
    bool enabled = false;
    double min_exposure_s = 20e-6;
    double target_gray = 128;
  };
  AutoExposure auto_exposure{};
  double frame_rate_hz = 0;
  double frame_timeout_s = 0;  // how long one grab waits for a frame
  TriggerMode trigger = TriggerMode::free_run;
  int buffer_count = 0;  // frame buffers allocated at start-up
  // Backend settings: set for every sub-mapping present in the file, and always for the
  // selected backend (with its defaults when the file has no sub-mapping for it).
  std::optional<SimCameraConfig> sim;
  std::optional<AravisCameraConfig> aravis;
  std::optional<V4l2CameraConfig> v4l2;
};

struct CalibrationConfig {
  Intrinsics intrinsics{};
  Distortion distortion{};
  LaserPlane laser_plane{};  // normalised: unit normal, d in mm
  Transform tool_T_camera = Transform::Identity();
  XyzRxRyRz tool_T_camera_xyzrpy{};  // the same transform as written (mm, rad)

  CameraModel camera_model() const { return CameraModel(intrinsics, distortion); }
  SensorModel sensor_model() const {
    return SensorModel(camera_model(), laser_plane, tool_T_camera);
  }
};

/// joint.template: the joint model's template (the extractor's FeatureParams, see
/// docs/extraction-features.md "Templates"). Every field is filled (the defaults are
/// FeatureParams' own); a key that does not apply to the joint type is an error, so only the
/// fields of the cell's joint type can differ from their defaults.
struct JointTemplate {
  DeeperDirection deeper = DeeperDirection::automatic;  // fillet, butt
  double min_angle_rad = 0;              // v_groove, fillet: least angle between two lines
  double min_score_margin = 0;           // fillet, butt: the best candidate beats the runner-up by this
  double fillet_min_leg_px = 0;
  double fillet_max_angle_rad = 0;       // the legs turn by at most this much (in the image)
  double fillet_max_step_px = 0;
  double fillet_max_round_px = 0;
  double butt_gap_px = 0;                // 0 = unknown
  double butt_min_gap_px = 0;
  double butt_max_gap_px = 0;
  double butt_max_hilo_px = 0;
  double lap_min_step_px = 0;
  double lap_max_angle_rad = 0;
  double v_groove_max_bevel_asymmetry_rad = 0;  // 0 = no check
};

struct JointConfig {
  JointType type = JointType::v_groove;
  double groove_angle_rad = 0;  // included angle; v_groove and fillet only (0 for lap, butt)
  double root_gap_mm = 0;
  double thickness_mm = 0;  // plate thickness (top sheet for lap)
  JointTemplate tmpl;       // joint.template
};

struct TrackingConfig {
  double travel_speed_mm_s = 0;
  double look_ahead_mm = 0;
  double downsample_distance_mm = 0;  // d_thres, MULTI eq. 11
  int pauta_window = 0;               // points per Pauta window, RTTW eq. 17
  double pauta_k_sigma = 0;           // reject |residual| > k * sigma
  int fit_neighbours = 0;             // m of MULTI eq. 12 (2m points per fit)
  double travel_angle_rad = 0;        // alpha, MULTI eq. 16
  double work_angle_rad = 0;          // beta
  double pitch_mm = 0;                // d, torch offset along the tool axis
  double control_rate_hz = 0;
  ExtractionMethod extraction = ExtractionMethod::barycentre;
};

struct SimRobotConfig {
  double lag_s = 0;         // first-order lag of the simulated axis servo
  double dead_time_s = 0;   // command-to-motion dead time
  double state_rate_hz = 0;
  double pose_noise_mm = 0;
};
struct TcpRobotConfig {
  std::string host;
  int port = 0;
  double cycle_s = 0;  // controller's real-time cycle
  TcpDialect dialect = TcpDialect::generic;
  std::optional<int> state_port;  // ur: the real-time state stream; nullopt = same as port
  double connect_timeout_s = 0;   // connect() waits this long for the first valid state
  double reconnect_min_s = 0;     // back-off after a lost connection: first wait ...
  double reconnect_max_s = 0;     // ... doubling up to this
  double send_timeout_s = 0;      // a send that cannot complete within this drops the link
  double watchdog_s = 0;          // the controller stops when no command came for this long
  int max_bad_messages = 0;       // consecutive invalid messages before the link is an error
};
struct ModbusRobotConfig {
  std::string host;
  int port = 0;
  int unit_id = 0;
  double response_timeout_s = 0;  // libmodbus response (and connect) timeout
  double cycle_s = 0;             // I/O thread period: setpoints + heartbeat out, pose in
  double link_timeout_s = 0;      // no good exchange for this long: link lost
  double reconnect_min_s = 0;     // reconnect back-off, doubling from min to max
  double reconnect_max_s = 0;
  ModbusValueType value_type = ModbusValueType::float32;
  ModbusWordOrder word_order = ModbusWordOrder::high_first;
  bool byte_swap = false;         // the two bytes of each register swapped
  double linear_scale = 1;        // register value = mm (mm/s) * linear_scale
  double angular_scale = 1;       // register value = rad (rad/s) * angular_scale
  ModbusOrientation orientation = ModbusOrientation::rpy;
  int command_register = 0;       // holding registers: vx vy vz wx wy wz (written)
  int heartbeat_register = 0;     // holding register: counter (written every cycle)
  int pose_register = 0;          // holding registers: x y z rx ry rz (read)
  std::optional<int> fault_register;  // holding register: non-zero = robot fault code
  std::optional<int> enable_coil;     // coil set by the cell PLC: robot enabled
};

struct RobotConfig {
  RobotBackend backend = RobotBackend::sim;
  double state_timeout_s = 0;
  double max_linear_speed_mm_s = 0;
  double max_angular_speed_rad_s = 0;
  double max_linear_accel_mm_s2 = 0;
  Vec3 workspace_min_mm = Vec3::Zero();  // robot.workspace: valid poses read back lie in it
  Vec3 workspace_max_mm = Vec3::Zero();
  std::optional<SimRobotConfig> sim;  // same rule as CameraConfig's sub-mappings
  std::optional<TcpRobotConfig> tcp;
  std::optional<ModbusRobotConfig> modbus;
};

struct SimWelderConfig {
  double arc_on_delay_s = 0;
  double arc_off_delay_s = 0;
};
struct ModbusWelderConfig {
  std::string host;
  int port = 0;
  int unit_id = 0;
  int arc_on_coil = 0;
  std::optional<int> arc_fault_input;  // discrete input, nullopt = not wired
  std::optional<int> arc_established_input;  // discrete input: arc burning, nullopt = not wired
  std::optional<int> heartbeat_register;     // holding register: counter written every cycle
  std::optional<int> fault_register;         // holding register: non-zero = power source fault code
  double response_timeout_s = 0;
  double cycle_s = 0;
  double link_timeout_s = 0;
  double reconnect_min_s = 0;
  double reconnect_max_s = 0;
};
struct SocketCanWelderConfig {
  std::string interface;
  int node_id = 0;
  int command_id = 0;    // arc on/off command frames (11-bit id)
  std::vector<std::uint8_t> arc_on_data, arc_off_data;  // 1..8 bytes each
  int heartbeat_id = 0;  // our heartbeat frame (1 byte counter)
  double heartbeat_period_s = 0;
  int status_id = 0;     // the power source's status frame
  int status_byte = 0, status_arc_bit = 0, status_fault_bit = 0;
  double status_timeout_s = 0;
};
struct RobotIoWelderConfig {
  int arc_on_output = 0;               // robot controller digital output
  std::optional<int> arc_fault_input;  // robot controller digital input, nullopt = not wired
};

struct WelderConfig {
  WelderBackend backend = WelderBackend::sim;
  std::optional<SimWelderConfig> sim;  // same rule as CameraConfig's sub-mappings
  std::optional<ModbusWelderConfig> modbus;
  std::optional<SocketCanWelderConfig> socketcan;
  std::optional<RobotIoWelderConfig> robot_io;
};

struct SafetyConfig {
  double camera_timeout_s = 0;  // Flag_cam: no valid frame for this long
  double max_invalid_s = 0;     // Flag_cam: invalid frames in a row for this long (the
                                // supervisor's frame count follows from the camera's rate)
  double max_deviation_mm = 0;  // Flag_R: measured vs expected position
  double max_deviation_rad = 0; // Flag_R: measured vs expected orientation
  double robot_state_timeout_s = 0;
  double heartbeat_timeout_s = 0;  // stages' heartbeats seen by the supervisor
  int flight_recorder_cycles = 0;  // control cycles kept for the post-mortem dump
};

struct ThreadConfig {
  int priority = 0;  // SCHED_FIFO priority 1..99; 0 = SCHED_OTHER
  int cpu = -1;      // core index; -1 = any
};

struct RealtimeConfig {
  RealtimePolicy policy = RealtimePolicy::warn;
  bool lock_memory = false;
  ThreadConfig capture, extraction, planner, motion, supervisor;
};

struct LoggingConfig {
  LogLevel level = LogLevel::info;
  double rate_limit_s = 0;  // identical messages within this time are counted, not printed
  int queue_size = 0;       // async logger queue (messages)
  std::optional<std::string> file;
};

struct ControlConfig {
  std::string socket_path;
};

struct CellConfig {
  std::string source_file;  // as given to the loader
  CellInfo cell;
  CameraConfig camera;
  CalibrationConfig calibration;
  JointConfig joint;
  TrackingConfig tracking;
  RobotConfig robot;
  WelderConfig welder;
  SafetyConfig safety;
  RealtimeConfig realtime;
  LoggingConfig logging;
  ControlConfig control;
};

// ---------------------------------------------------------------------------------------
// Loading.

struct ConfigError {
  std::string file;
  int line = 0;          // 1-based; 0 if unknown
  std::string key_path;  // e.g. "camera.frame_rate_hz"; empty for file-level problems
  std::string message;   // "what is wrong (expected ...)"
  /// "file:line: key.path: message" (the line and the key path are left out when unknown).
  std::string to_string() const;
};

struct LoadResult {
  std::optional<CellConfig> config;  // set only when errors is empty
  std::vector<ConfigError> errors;   // all errors of the file, in line order
  bool unreadable = false;           // file missing or unreadable: errors[0] says why
  bool ok() const { return config.has_value() && errors.empty(); }
};

/// Reads and validates a cell configuration file. Never throws.
LoadResult load_cell_config(const std::string& path);
/// Same, from text; file_name is used in the error messages only. Never throws.
LoadResult parse_cell_config(const std::string& yaml_text, const std::string& file_name);

/// One line, e.g. "cell 'sim-cell-1': camera sim 1536x1024 @ 30 Hz, robot sim, welder sim,
/// joint v_groove".
std::string summary(const CellConfig& c);

/// Where the laser line lies ahead of the tool point along the tool's X axis at `standoff_mm`
/// below it (the tool's Z): the calibration's laser plane (through tool_T_camera) cut with
/// that line; empty when the plane is parallel to it or standoff_mm is not finite.
std::optional<double> laser_look_ahead_mm(const CellConfig& cell, double standoff_mm = 0);

// ---------------------------------------------------------------------------------------
// The keys the loader accepts.

enum class KeyType { mapping, string, path, host, boolean, integer, number, vector3, choice };

struct KeyDoc {
  std::string path;  // full dotted path, e.g. "camera.aravis.device_id"
  KeyType type = KeyType::string;
  std::string unit;  // as the key's suffix reads: "ms", "mm", "deg", "Hz", "mm/s"; "" if none
  /// Required whenever its parent mapping is read (a key of a backend sub-mapping is only
  /// read when that sub-mapping is present or its backend is selected).
  bool required = false;
  std::string required_when;  // extra condition for optional keys, e.g. "camera.backend is aravis"
  std::string default_value;  // YAML text used when the key is absent; "" when none
  std::string default_note;   // shown instead of default_value when the default depends on others
  std::optional<double> min, max;    // inclusive range of numbers, integers, vector3 elements
  std::vector<std::string> choices;  // for KeyType::choice
  std::string range_note;            // extra range text, e.g. "0 (auto) or 576 … 9216"
  std::string description;           // one line

  std::string type_name() const;   // "number", "integer", "bool", "string", "path", ...
  std::string range_text() const;  // "1 … 1000", "sim, aravis, v4l2", "" when unrestricted
  std::string default_text() const;  // "required", "30", "none", "required when …"
};

const std::vector<KeyDoc>& documented_keys();
/// The documentation of one key by its full dotted path; nullptr if there is none.
const KeyDoc* find_key(std::string_view path);

}  // namespace seamtrack::config
