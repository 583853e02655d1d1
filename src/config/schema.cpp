// The table of every key the cell-config loader accepts, declared with the shared
// SchemaBuilder (schema_reader.hpp). The loader (cell_config.cpp) reads each key through
// this table (type, range, default), so what is documented here is exactly what is
// accepted; docs/config.md is checked against it by a unit test.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/config/schema_reader.hpp"

#include <utility>

namespace seamtrack::config {
namespace {

Schema build_schema() {
  SchemaBuilder t;

  // ---- cell ----
  t.map("cell", "Identity of the welding cell.").required();
  t.str("cell.name",
        "Cell name shown in logs, the summary and the control socket; letters, digits, "
        "'-', '_', '.' (at most 64).")
      .required();
  t.str("cell.description", "Free text for people (line, station, workpiece family).").def("\"\"");

  // ---- camera ----
  t.map("camera", "The laser-line camera.").required();
  t.choice("camera.backend", names_of(all_camera_backends),
           "Camera HAL: sim (built-in renderer), aravis (GigE Vision / USB3 Vision), "
           "v4l2 (Video4Linux2).")
      .required();
  t.integer("camera.width_px", "px", 16, 16384, "Sensor width (full frame).").required();
  t.integer("camera.height_px", "px", 16, 16384, "Sensor height (full frame).").required();
  t.map("camera.roi", "Region of interest read out of the sensor; must lie inside it.")
      .def_note("full sensor");
  t.integer("camera.roi.x_px", "px", 0, 16383, "Left column of the ROI.").def("0");
  t.integer("camera.roi.y_px", "px", 0, 16383, "Top row of the ROI.").def("0");
  t.integer("camera.roi.width_px", "px", 8, 16384, "ROI width; x_px + width_px <= camera.width_px.")
      .required();
  t.integer("camera.roi.height_px", "px", 8, 16384,
            "ROI height; y_px + height_px <= camera.height_px.")
      .required();
  t.number("camera.exposure_us", "us", 1, 1000000, "Exposure time.").def("500");
  t.number("camera.gain_db", "dB", 0, 48, "Analogue gain.").def("0");
  t.map("camera.auto_exposure",
        "Auto-exposure under the arc's light: shortens the exposure while glare saturates the "
        "plates beside the laser line and lengthens it again, up to camera.exposure_us, when the "
        "glare fades (docs/hardware.md, \"Auto-exposure\").")
      .def_note("off");
  t.boolean("camera.auto_exposure.enabled", "Whether the exposure follows the light beside the stripe.")
      .def("false");
  t.number("camera.auto_exposure.min_exposure_us", "us", 1, 1000000,
           "The shortest exposure it sets; at most camera.exposure_us.")
      .def("20");
  t.number("camera.auto_exposure.target_gray", "", 16, 224,
           "The gray level it keeps the plates beside the stripe at or below (8-bit).")
      .def("128");
  t.number("camera.frame_rate_hz", "Hz", 1, 1000,
           "Frame rate (free_run) or the expected trigger rate (hardware).")
      .def("30");
  t.number("camera.frame_timeout_ms", "ms", 1, 10000,
           "How long one grab waits for a frame before it reports a timeout; longer than one "
           "frame period.")
      .def("200");
  t.choice("camera.trigger", names_of(all_trigger_modes),
           "free_run: the camera paces itself; hardware: one frame per pulse on its trigger input.")
      .def("free_run");
  t.integer("camera.buffer_count", "", 2, 256,
            "Frame buffers allocated at start-up: buffer_count / frame_rate_hz seconds of frames the extraction may fall behind by before a frame is dropped (8 ms at 1000 Hz; 32 there, docs/benchmarks.md).").def("8");
  t.map("camera.sim", "Settings of the simulated camera.").def_note("defaults");
  t.number("camera.sim.stripe_width_px", "px", 0.5, 100,
           "Width (FWHM) of the rendered laser stripe.")
      .def("5");
  t.path("camera.sim.scenario",
         "Scenario the simulated cell runs (workpiece, image disturbances, faults; see "
         "docs/simulator.md); a relative path is relative to the folder of this file.")
      .def("\"\"")
      .def_note("none");
  t.map("camera.aravis", "Settings of the Aravis (GigE Vision / USB3 Vision) camera.")
      .required_when("camera.backend is aravis");
  t.str("camera.aravis.device_id",
        "Aravis device id (as `arv-tool-0.8` lists it, e.g. Basler-21234567) or the camera's IP "
        "address.")
      .required();
  t.integer("camera.aravis.packet_size_bytes", "bytes", 0, 16384,
            "GigE Vision stream packet size; 0 negotiates the largest the network allows.")
      .def("0")
      .range_note("0 (auto) or 576 … 16384");
  t.boolean("camera.aravis.packet_resend", "Ask the camera to resend lost GigE Vision packets.")
      .def("true");
  t.choice("camera.aravis.pixel_format", names_of(all_aravis_pixel_formats),
           "GenICam PixelFormat.")
      .def("Mono8");
  t.choice("camera.aravis.interfaces", names_of(all_aravis_interfaces),
           "Aravis interfaces searched for device_id: any (GigE Vision and USB3 Vision), gige, "
           "usb3, or fake (only Aravis's in-process Fake camera, device_id Fake_1: for tests; "
           "nothing is sent on the network).")
      .def("any")
      .noun("Aravis interface");
  t.number("camera.aravis.packet_delay_us", "us", 0, 100000,
           "GigE Vision inter-packet delay (GevSCPD), to spread a frame's packets when several "
           "cameras share a link; 0 = none.")
      .def("0");
  t.str("camera.aravis.trigger_source",
        "GenICam TriggerSource used when camera.trigger is hardware (e.g. Line1 on Basler, "
        "Line0 on FLIR).")
      .def("Line1");
  t.map("camera.v4l2", "Settings of the V4L2 camera.").def_note("defaults");
  t.path("camera.v4l2.device", "Video device node (absolute path).").def("/dev/video0");
  t.choice("camera.v4l2.pixel_format", names_of(all_v4l2_pixel_formats),
           "V4L2 pixel format (fourcc name).")
      .def("GREY");

  // ---- calibration ----
  t.map("calibration", "Sensor calibration: camera, laser plane, hand-eye.").required();
  t.map("calibration.intrinsics", "Pinhole intrinsics of the camera (OpenCV's camera matrix).")
      .required();
  t.number("calibration.intrinsics.fx_px", "px", 1, 1000000, "Focal length along x.").required();
  t.number("calibration.intrinsics.fy_px", "px", 1, 1000000, "Focal length along y.").required();
  t.number("calibration.intrinsics.cx_px", "px", 0, 16384,
           "Principal point x; inside the sensor (0 … camera.width_px).")
      .required();
  t.number("calibration.intrinsics.cy_px", "px", 0, 16384,
           "Principal point y; inside the sensor (0 … camera.height_px).")
      .required();
  t.map("calibration.distortion", "Lens distortion (MULTI eq. 1, RTTW eq. 2).")
      .def_note("no distortion");
  t.choice("calibration.distortion.model", names_of(all_distortion_models),
           "brown: OpenCV's k1 k2 p1 p2 k3; division: one-coefficient division model; none.")
      .def("brown");
  for (const char* k : {"k1", "k2", "k3"}) {
    t.number(std::string("calibration.distortion.") + k, "", -1000, 1000,
             std::string("Radial coefficient ") + k + " (model brown only).")
        .def("0");
  }
  for (const char* k : {"p1", "p2"}) {
    t.number(std::string("calibration.distortion.") + k, "", -1000, 1000,
             std::string("Tangential coefficient ") + k + " (model brown only).")
        .def("0");
  }
  t.number("calibration.distortion.k", "", -100, 100,
           "Division-model coefficient in normalised units (model division only).")
      .def("0");
  t.map("calibration.laser_plane",
        "Laser plane a·x + b·y + c·z + d = 0 in the camera frame (MULTI eq. 3); normalised on "
        "load, the normal (a, b, c) must not be zero.")
      .required();
  t.unbounded("calibration.laser_plane.a", "", "Plane normal, x component.").required();
  t.unbounded("calibration.laser_plane.b", "", "Plane normal, y component.").required();
  t.unbounded("calibration.laser_plane.c", "", "Plane normal, z component.").required();
  t.unbounded("calibration.laser_plane.d_mm", "mm",
              "Plane offset (for the normal as written); the plane must not pass within 1 mm of "
              "the camera centre.")
      .required();
  t.map("calibration.hand_eye", "Hand-eye calibration.").required();
  t.map("calibration.hand_eye.tool_T_camera",
        "Camera frame in the tool (flange/TCP) frame: p_tool = tool_T_camera · p_camera.")
      .required();
  t.vec3("calibration.hand_eye.tool_T_camera.xyz_mm", "mm", -5000, 5000,
         "Translation [x, y, z].")
      .required();
  t.vec3("calibration.hand_eye.tool_T_camera.rpy_deg", "deg", -360, 360,
         "Rotation [rx, ry, rz], robot convention R = Rz·Ry·Rx.")
      .required();

  // ---- joint ----
  t.map("joint", "The joint to be welded.").required();
  t.choice("joint.type", names_of(all_joint_types),
           "Joint geometry; selects the feature extractor.")
      .required();
  t.number("joint.groove_angle_deg", "deg", 10, 170,
           "Included angle between the two faces (the bevels of a V-groove, the plates of a "
           "fillet); v_groove and fillet only.")
      .def_note("60 (v_groove), 90 (fillet)");
  t.number("joint.root_gap_mm", "mm", 0, 20, "Gap between the parts at the root.").def("0");
  t.number("joint.thickness_mm", "mm", 0.3, 300, "Plate thickness (the top sheet for lap).")
      .def("10");
  t.map("joint.template",
        "The joint model's template: what a joint of this cell looks like in the image (see "
        "docs/extraction-features.md, Templates; `seamtrack teach` measures it); each key "
        "applies only to the joint types it names.")
      .def_note("defaults");
  t.choice("joint.template.deeper", names_of(all_deeper_directions),
           "Which image direction is farther from the sensor: down (larger rows, the reference "
           "mounting), up (a sensor mounted the other way up) or auto (from the calibration; "
           "without one both are tried); fillet and butt.")
      .def("auto")
      .noun("deeper direction");
  t.number("joint.template.min_angle_deg", "deg", 1, 45,
           "Least angle in the image between two lines of the model (a fillet's legs, a "
           "V-groove's bevel and top lines); smaller turns are no corner; v_groove and fillet.")
      .def("5");
  t.number("joint.template.min_score_margin", "", 0, 1,
           "The best candidate's score (0 … 1) must beat the runner-up's by this much, else the "
           "frame is refused as ambiguous; fillet and butt.")
      .def("0.1");
  t.number("joint.template.fillet_min_leg_px", "px", 10, 5000,
           "Each leg of the corner is explained over at least this many columns; fillet only.")
      .def("80");
  t.number("joint.template.fillet_max_angle_deg", "deg", 10, 179,
           "The legs turn (in the image) by at most this much; above min_angle_deg; fillet only.")
      .def("170");
  t.number("joint.template.fillet_max_step_px", "px", 0, 1000,
           "A step at the root (one leg's stripe ending nearer the sensor than the other's) up to "
           "this high is accepted, the deeper end being the root; fillet only.")
      .def("45");
  t.number("joint.template.fillet_max_round_px", "px", 0, 5000,
           "A rounded or flat root bridged between the legs' ends up to this many columns; "
           "fillet only.")
      .def("200");
  t.number("joint.template.butt_gap_px", "px", 0, 1000,
           "Expected gap width (columns between the plate edges); 0 = unknown; a gap that shows "
           "as a hole in the stripe is only accepted with it; within butt_min_gap_px … "
           "butt_max_gap_px; butt only.")
      .def("0");
  t.number("joint.template.butt_min_gap_px", "px", 1, 1000,
           "Narrowest gap (columns between the plate edges); butt only.")
      .def("3");
  t.number("joint.template.butt_max_gap_px", "px", 1, 1000,
           "Widest gap; at least butt_min_gap_px; butt only.")
      .def("60");
  t.number("joint.template.butt_max_hilo_px", "px", 3, 500,
           "Highest hi-lo step between the two plates (a higher step is two surfaces, not a "
           "butt joint); butt only.")
      .def("10");
  t.number("joint.template.lap_min_step_px", "px", 1, 1000,
           "Lowest step between the top sheet and the lower plate; lap only.")
      .def("3");
  t.number("joint.template.lap_max_angle_deg", "deg", 0.5, 45,
           "Largest angle in the image between the upper and the lower line; lap only.")
      .def("6");
  t.number("joint.template.v_groove_max_bevel_asymmetry_deg", "deg", 0, 45,
           "The two bevels' angles to the top surface differ at most this much (in the laser "
           "plane); 0 = no check; 8 allows the oblique cut of a curving seam 50 mm ahead of the "
           "torch; v_groove only.")
      .def("8");

  // ---- tracking ----
  t.map("tracking", "Seam tracking: look-ahead buffer, trajectory, torch posture.").required();
  t.number("tracking.travel_speed_mm_s", "mm/s", 0.1, 500,
           "Welding travel speed (delta of MULTI eq. 18); at most robot.max_linear_speed_mm_s.")
      .required();
  t.number("tracking.look_ahead_mm", "mm", 5, 500,
           "Distance from the laser line to the torch along the seam.")
      .def("50");
  t.number("tracking.downsample_distance_mm", "mm", 0.01, 20,
           "Keep a seam point only this far from the last kept one (d_thres, MULTI eq. 11).")
      .def("1");
  t.integer("tracking.pauta_window", "", 5, 1000,
            "Points per window of the Pauta outlier filter (RTTW eq. 17).")
      .def("20");
  t.number("tracking.pauta_k_sigma", "", 1, 5,
           "The Pauta filter rejects points whose residual exceeds k·sigma.")
      .def("2");
  t.integer("tracking.fit_neighbours", "", 2, 100,
            "m of MULTI eq. 12: the tangent is fitted over 2m neighbouring points.")
      .def("5");
  t.number("tracking.travel_angle_deg", "deg", -45, 45,
           "Travel angle alpha of the torch (MULTI eq. 16–17).")
      .def("0");
  t.number("tracking.work_angle_deg", "deg", -60, 60,
           "Work angle beta of the torch (MULTI eq. 16–17).")
      .def("0");
  t.number("tracking.pitch_mm", "mm", 0, 100,
           "Torch offset d along the tool axis (MULTI eq. 16–17).")
      .def("15");
  t.number("tracking.control_rate_hz", "Hz", 125, 1000,
           "Rate of the motion-streaming loop.")
      .def("250");
  t.choice("tracking.extraction", names_of(all_extraction_methods),
           "Stripe centre-line method: barycentre (gray barycentre per column, RTTW eq. 12) or "
           "steger.")
      .def("barycentre")
      .noun("extraction method");

  // ---- robot ----
  t.map("robot", "The robot controller.").required();
  t.choice("robot.backend", names_of(all_robot_backends),
           "Robot HAL: sim (built-in), tcp (streaming over TCP), modbus (Modbus/TCP).")
      .required();
  t.number("robot.state_timeout_ms", "ms", 1, 5000,
           "How long a read of the robot state waits before it reports a communication error.")
      .def("20");
  t.number("robot.max_linear_speed_mm_s", "mm/s", 1, 2000,
           "Limit on the commanded TCP speed.")
      .def("100");
  t.number("robot.max_angular_speed_deg_s", "deg/s", 1, 360,
           "Limit on the commanded TCP rotation speed.")
      .def("45");
  t.number("robot.max_linear_accel_mm_s2", "mm/s²", 10, 50000,
           "Limit on the commanded TCP acceleration.")
      .def("1000");
  t.map("robot.workspace",
        "Box in the base frame that every pose read back from the controller must lie in; a "
        "pose outside it is rejected as invalid (a corrupt or misconfigured feedback).")
      .def_note("±3000 mm");
  t.vec3("robot.workspace.min_mm", "mm", -100000, 100000, "Lower corner [x, y, z].")
      .def("[-3000, -3000, -3000]");
  t.vec3("robot.workspace.max_mm", "mm", -100000, 100000, "Upper corner [x, y, z].")
      .def("[3000, 3000, 3000]");
  t.map("robot.sim", "Settings of the simulated robot.").def_note("defaults");
  t.number("robot.sim.lag_ms", "ms", 0, 1000, "Time constant of the simulated servo lag.")
      .def("8");
  t.number("robot.sim.dead_time_ms", "ms", 0, 1000, "Delay from command to motion.").def("4");
  t.number("robot.sim.state_rate_hz", "Hz", 10, 1000, "Rate of the simulated pose feedback.")
      .def("125");
  t.number("robot.sim.pose_noise_mm", "mm", 0, 10,
           "Standard deviation of the noise on the reported position.")
      .def("0.01");
  t.map("robot.tcp", "Settings of the TCP streaming robot interface.")
      .required_when("robot.backend is tcp");
  t.host("robot.tcp.host", "Robot controller's host name or IP address.").required();
  t.integer("robot.tcp.port", "", 1, 65535, "TCP port of the streaming interface.").required();
  t.number("robot.tcp.cycle_ms", "ms", 1, 100,
           "Controller's real-time cycle (e.g. 4 for ABB EGM / KUKA RSI, 8 for UR CB3).")
      .def("8");
  t.choice("robot.tcp.dialect", names_of(all_tcp_dialects),
           "Wire protocol (docs/protocols.md): ur (URScript speedl + real-time state stream) or "
           "generic (seamtrack's line protocol).")
      .def("generic");
  t.integer("robot.tcp.state_port", "", 1, 65535,
            "ur: port of the real-time state stream (30003); the URScript commands go to "
            "robot.tcp.port.")
      .def_note("robot.tcp.port");
  t.number("robot.tcp.connect_timeout_ms", "ms", 10, 60000,
           "How long start-up waits for the connection and the first valid state.")
      .def("2000");
  t.number("robot.tcp.reconnect_min_ms", "ms", 10, 60000,
           "First wait before reconnecting after a lost connection (doubles each failure).")
      .def("100");
  t.number("robot.tcp.reconnect_max_ms", "ms", 10, 600000,
           "Longest wait between reconnection attempts; at least reconnect_min_ms.")
      .def("2000");
  t.number("robot.tcp.send_timeout_ms", "ms", 1, 10000,
           "A command that cannot be sent within this drops the connection (then reconnect).")
      .def("20");
  t.number("robot.tcp.watchdog_ms", "ms", 2, 10000,
           "The controller stops the robot when no velocity command came for this long (ur: "
           "the speedl time); longer than cycle_ms.")
      .def("100");
  t.integer("robot.tcp.max_bad_messages", "", 1, 1000,
            "Invalid messages in a row (garbage, non-finite, outside robot.workspace) before the "
            "link is an error and the connection is dropped.")
      .def("5");
  t.map("robot.modbus", "Settings of the Modbus/TCP robot interface.")
      .required_when("robot.backend is modbus");
  t.host("robot.modbus.host", "Robot controller's host name or IP address.").required();
  t.integer("robot.modbus.port", "", 1, 65535, "Modbus/TCP port.").def("502");
  t.integer("robot.modbus.unit_id", "", 0, 255, "Modbus unit identifier.").def("1");
  t.number("robot.modbus.response_timeout_ms", "ms", 1, 5000,
           "libmodbus response timeout of one request (also the connect timeout).")
      .def("20");
  t.number("robot.modbus.cycle_ms", "ms", 1, 100,
           "Period of the I/O thread: setpoints and heartbeat written, pose read back, each cycle.")
      .def("8");
  t.number("robot.modbus.link_timeout_ms", "ms", 5, 10000,
           "No successful exchange for this long: the link is lost; longer than cycle_ms and "
           "response_timeout_ms.")
      .def("100");
  t.number("robot.modbus.reconnect_min_ms", "ms", 1, 60000,
           "First wait before reconnecting after a lost link; doubles up to reconnect_max_ms.")
      .def("100");
  t.number("robot.modbus.reconnect_max_ms", "ms", 1, 60000,
           "Longest wait between reconnection attempts; at least reconnect_min_ms.")
      .def("2000");
  t.choice("robot.modbus.value_type", names_of(all_modbus_value_types),
           "Encoding of every setpoint and pose value: float32 or int32 (two registers) or int16 "
           "(one), after the scale.")
      .def("float32")
      .noun("value type");
  t.choice("robot.modbus.word_order", names_of(all_modbus_word_orders),
           "float32/int32: high_first puts the high 16 bits in the lower address (ABCD), "
           "low_first in the higher (CDAB).")
      .def("high_first")
      .noun("word order");
  t.boolean("robot.modbus.byte_swap",
            "Swap the two bytes of every register (BADC / DCBA devices).")
      .def("false");
  t.number("robot.modbus.linear_scale", "", 1e-6, 1e6,
           "Register value = mm (pose) or mm/s (setpoint) × linear_scale, e.g. 10 for 0.1 mm.")
      .def("1");
  t.number("robot.modbus.angular_scale", "", 1e-6, 1e6,
           "Register value = rad (pose) or rad/s (setpoint) × angular_scale, e.g. 57.2957795 "
           "for degrees, 1000 for mrad.")
      .def("1");
  t.choice("robot.modbus.orientation", names_of(all_modbus_orientations),
           "Orientation of the pose read back: rpy (rx, ry, rz with R = Rz·Ry·Rx) or "
           "rotation_vector (axis × angle).")
      .def("rpy")
      .noun("orientation");
  t.integer("robot.modbus.command_register", "", 0, 65535,
            "First holding register of the setpoints vx vy vz wx wy wz (base frame), written "
            "each cycle (FC16).")
      .def("0");
  t.integer("robot.modbus.heartbeat_register", "", 0, 65535,
            "Holding register of the heartbeat counter (+1 each cycle, wraps at 65535).")
      .def("12");
  t.integer("robot.modbus.pose_register", "", 0, 65535,
            "First holding register of the tool pose x y z rx ry rz (base frame), read each "
            "cycle (FC03).")
      .def("100");
  t.integer("robot.modbus.fault_register", "", 0, 65535,
            "Holding register of the robot's fault code; non-zero: robot fault (link error).")
      .def_note("none (not wired)");
  t.integer("robot.modbus.enable_coil", "", 0, 65535,
            "Coil the cell PLC sets while the robot may move; off: zero setpoints, commands "
            "rejected.")
      .def_note("none (always enabled)");

  // ---- welder ----
  t.map("welder", "The welding power source.").required();
  t.choice("welder.backend", names_of(all_welder_backends),
           "Welder HAL: sim, modbus (Modbus/TCP), socketcan (CAN bus), robot_io (the robot "
           "controller's digital I/O).")
      .required();
  t.map("welder.sim", "Settings of the simulated welder.").def_note("defaults");
  t.number("welder.sim.arc_on_delay_ms", "ms", 0, 5000, "Delay from arc-on command to arc.")
      .def("50");
  t.number("welder.sim.arc_off_delay_ms", "ms", 0, 5000, "Delay from arc-off command to no arc.")
      .def("10");
  t.map("welder.modbus", "Settings of the Modbus/TCP welder interface.")
      .required_when("welder.backend is modbus");
  t.host("welder.modbus.host", "Power source's host name or IP address.").required();
  t.integer("welder.modbus.port", "", 1, 65535, "Modbus/TCP port.").def("502");
  t.integer("welder.modbus.unit_id", "", 0, 255, "Modbus unit identifier.").def("1");
  t.integer("welder.modbus.arc_on_coil", "", 0, 65535, "Coil that switches the arc on.")
      .required();
  t.integer("welder.modbus.arc_fault_input", "", 0, 65535,
            "Discrete input that reports an arc fault.")
      .def_note("none (not wired)");
  t.integer("welder.modbus.arc_established_input", "", 0, 65535,
            "Discrete input that reports a burning arc (current flowing); without it the arc "
            "coil read back is the arc state.")
      .def_note("none (not wired)");
  t.integer("welder.modbus.heartbeat_register", "", 0, 65535,
            "Holding register of a heartbeat counter written each cycle (+1, wraps at 65535).")
      .def_note("none (not wired)");
  t.integer("welder.modbus.fault_register", "", 0, 65535,
            "Holding register of the power source's fault code; non-zero: arc fault.")
      .def_note("none (not wired)");
  t.number("welder.modbus.response_timeout_ms", "ms", 1, 5000,
           "libmodbus response timeout of one request (also the connect timeout); bounds how "
           "long arc_off() can take.")
      .def("20");
  t.number("welder.modbus.cycle_ms", "ms", 1, 1000,
           "Period of the I/O thread: arc coil and heartbeat written, fault inputs read, each "
           "cycle.")
      .def("10");
  t.number("welder.modbus.link_timeout_ms", "ms", 5, 10000,
           "No successful exchange for this long: the link is lost (arc fault); longer than "
           "cycle_ms and response_timeout_ms.")
      .def("200");
  t.number("welder.modbus.reconnect_min_ms", "ms", 1, 60000,
           "First wait before reconnecting after a lost link; doubles up to reconnect_max_ms.")
      .def("100");
  t.number("welder.modbus.reconnect_max_ms", "ms", 1, 60000,
           "Longest wait between reconnection attempts; at least reconnect_min_ms.")
      .def("2000");
  t.map("welder.socketcan", "Settings of the CAN-bus welder interface.")
      .required_when("welder.backend is socketcan");
  t.str("welder.socketcan.interface", "SocketCAN network interface (at most 15 characters).")
      .def("can0");
  t.integer("welder.socketcan.node_id", "", 1, 127, "Node id of the power source on the bus.")
      .required();
  t.integer("welder.socketcan.command_id", "", 1, 2047,
            "11-bit id of the arc on/off command frames we send.")
      .def_note("512 + node_id (0x200 + node_id)");
  t.str("welder.socketcan.arc_on_data",
        "Payload of the arc-on command: 1 to 8 bytes in hex, e.g. \"01\" or \"01 00 2a\".")
      .def("\"01\"");
  t.str("welder.socketcan.arc_off_data", "Payload of the arc-off command (same form).")
      .def("\"00\"");
  t.integer("welder.socketcan.heartbeat_id", "", 1, 2047,
            "11-bit id of our heartbeat frame (1 byte: a counter); the power source stops the arc "
            "when it stops coming.")
      .def_note("256 + node_id (0x100 + node_id)");
  t.number("welder.socketcan.heartbeat_period_ms", "ms", 5, 1000,
           "Period of our heartbeat frame.")
      .def("50");
  t.integer("welder.socketcan.status_id", "", 1, 2047,
            "11-bit id of the power source's status frame.")
      .def_note("384 + node_id (0x180 + node_id)");
  t.integer("welder.socketcan.status_byte", "", 0, 7,
            "Byte of the status frame that holds the arc and fault bits.")
      .def("0");
  t.integer("welder.socketcan.status_arc_bit", "", 0, 7, "Bit of status_byte set while the arc burns.")
      .def("0");
  t.integer("welder.socketcan.status_fault_bit", "", 0, 7,
            "Bit of status_byte set while the power source reports a fault.")
      .def("1");
  t.number("welder.socketcan.status_timeout_ms", "ms", 10, 10000,
           "No status frame for this long is a welder fault.")
      .def("250");
  t.map("welder.robot_io", "Settings of the welder wired to the robot controller's I/O.")
      .required_when("welder.backend is robot_io");
  t.integer("welder.robot_io.arc_on_output", "", 0, 4095,
            "Robot controller digital output that switches the arc on.")
      .required();
  t.integer("welder.robot_io.arc_fault_input", "", 0, 4095,
            "Robot controller digital input that reports an arc fault.")
      .def_note("none (not wired)");

  // ---- safety ----
  t.map("safety", "Supervisor limits (MULTI §2.2 (3)): any trip stops the arc and the robot.")
      .def_note("defaults");
  t.number("safety.camera_timeout_ms", "ms", 5, 5000,
           "Flag_cam when no frame arrives for this long (invalid frames: max_invalid_ms); longer than one frame period.")
      .def("100");
  t.number("safety.max_invalid_ms", "ms", 1, 60000,
           "Flag_cam when the frames have been invalid (read, no joint found in them) for this long "
           "in a row: the frames of this many ms at camera.frame_rate_hz, at least one (333 ms: 10 "
           "frames at 30 frames/s, 100 at 300). Was max_invalid_frames, a count of frames.")
      .def("333");
  t.number("safety.max_deviation_mm", "mm", 0.1, 100,
           "Flag_R when the measured TCP position is this far from the expected one.")
      .def("5");
  t.number("safety.max_deviation_deg", "deg", 0.1, 90,
           "Flag_R when the measured TCP orientation is this far from the expected one.")
      .def("5");
  t.number("safety.robot_state_timeout_ms", "ms", 5, 5000,
           "Flag_R when no fresh robot state arrives for this long.")
      .def("100");
  t.number("safety.heartbeat_timeout_ms", "ms", 10, 60000,
           "Trip when a pipeline stage's heartbeat stops for this long.")
      .def("500");
  t.integer("safety.flight_recorder_cycles", "", 0, 1000000,
            "Control cycles kept in memory and dumped after a trip (0 = off).")
      .def("5000");

  // ---- realtime ----
  t.map("realtime", "Real-time scheduling of the pipeline threads.").def_note("defaults");
  t.choice("realtime.policy", names_of(all_realtime_policies),
           "When a priority, CPU affinity or memory lock cannot be applied: warn (log and go on) "
           "or enforce (refuse to start).")
      .def("warn");
  t.boolean("realtime.lock_memory", "mlockall() at start-up so no page fault hits a stage.")
      .def("true");
  t.map("realtime.threads", "Per-thread priority and CPU.").def_note("defaults");
  const std::pair<const char*, const char*> threads[] = {
      {"capture", "70"}, {"extraction", "60"}, {"planner", "50"}, {"motion", "80"},
      {"supervisor", "90"}};
  for (const auto& [name, prio] : threads) {
    const std::string base = std::string("realtime.threads.") + name;
    t.map(base, std::string("The ") + name + " thread.").def_note("defaults");
    t.integer(base + ".priority", "", 0, 99,
              std::string("SCHED_FIFO priority of the ") + name +
                  " thread (1 … 99); 0 = SCHED_OTHER.")
        .def(prio);
    t.integer(base + ".cpu", "", -1, 1023,
              std::string("CPU core the ") + name + " thread is pinned to; -1 = any.")
        .def("-1");
  }

  // ---- logging ----
  t.map("logging", "Logging.").def_note("defaults");
  t.choice("logging.level", names_of(all_log_levels), "Lowest level written.").def("info");
  t.number("logging.rate_limit_ms", "ms", 0, 3600000,
           "Repeats of the same message within this time are counted, not written (0 = off).")
      .def("1000");
  t.integer("logging.queue_size", "", 16, 1048576,
            "Messages the asynchronous logger can hold (the real-time threads never block on it).")
      .def("8192");
  t.path("logging.file", "Also write the log to this file (absolute path).")
      .def_note("none (journald / stderr only)");

  // ---- control ----
  t.map("control", "Control interface of the daemon.").def_note("defaults");
  t.path("control.socket_path", "Unix socket the seamtrack CLI talks to (absolute, < 108 bytes).")
      .def("/run/seamtrack/seamtrackd.sock");

  return std::move(t).build("cell configuration");
}

}  // namespace

const Schema& cell_config_schema() {
  static const Schema schema = build_schema();
  return schema;
}

const std::vector<KeyDoc>& documented_keys() { return cell_config_schema().keys(); }

const KeyDoc* find_key(std::string_view path) { return cell_config_schema().find(path); }

std::string KeyDoc::type_name() const {
  switch (type) {
    case KeyType::mapping: return "mapping";
    case KeyType::string: return "string";
    case KeyType::path: return "path";
    case KeyType::host: return "host";
    case KeyType::boolean: return "bool";
    case KeyType::integer: return "integer";
    case KeyType::number: return "number";
    case KeyType::vector3: return "[3 numbers]";
    case KeyType::choice: return "choice";
  }
  return "?";
}

std::string KeyDoc::range_text() const {
  if (!choices.empty()) {
    std::string s;
    for (const std::string& c : choices) {
      if (!s.empty()) s += ", ";
      s += c;
    }
    return s;
  }
  if (!range_note.empty()) return range_note;
  if (min && max) return format_number(*min) + " … " + format_number(*max);
  if (type == KeyType::number) return "finite";
  return "";
}

std::string KeyDoc::default_text() const {
  if (required) return "required";
  if (!required_when.empty()) return "required when " + required_when;
  if (!default_note.empty()) return default_note;
  if (!default_value.empty()) return default_value;
  if (type == KeyType::mapping) return "optional";
  return "none";
}

}  // namespace seamtrack::config
