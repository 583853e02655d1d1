#pragma once
// The tracking pipeline (docs/pipeline.md): four threads connected by fixed-capacity SPSC
// queues, all allocated in the constructor.
//
//   [capture] --FramePool handles--> [extraction] --SeamMsg--> [planner] --PathMsg--> [motion]
//     camera HAL                     stripe, features,          Pauta, down-sampling,    PBVS law at the
//     grab into pooled frames        pixel -> camera -> base    tangent, posture,        control rate,
//                                    with PoseHistory::pose_at  tracking targets         limits -> robot HAL
//                                    (frame timestamp)                                   robot state ->
//                                                                                        LatestSlot, PoseHistory
//
// The clock is injected (hal::WallClock in the daemon, LockstepClock in `seamtrack sim` and
// the tests); so is the way a thread joins the clock (ThreadBinder: nothing for the wall
// clock, a lockstep participant for the lockstep clock). There is no simulation branch.
//
// Steady state: no allocation, no lock, no exception, no blocking call other than the
// clock's sleep_until() and the camera's grab(); stages poll their input queues on their
// own period. Every command sent is finite and within the configured limits.
//
// The stages are plain classes (ExtractionStage, PlannerStage, MotionStage) so that tests
// and benchmarks can drive them without threads.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/core/job_motion.hpp"
#include "seamtrack/core/lookahead.hpp"
#include "seamtrack/core/pauta.hpp"
#include "seamtrack/core/posture.hpp"
#include "seamtrack/core/trajectory.hpp"
#include "seamtrack/core/velocity_law.hpp"
#include "seamtrack/core/waypoint_move.hpp"
#include "seamtrack/extract/exposure.hpp"
#include "seamtrack/extract/extractor.hpp"
#include "seamtrack/hal/camera.hpp"
#include "seamtrack/hal/clock.hpp"
#include "seamtrack/hal/robot.hpp"
#include "seamtrack/hal/welder.hpp"
#include "seamtrack/runtime/frame_pool.hpp"
#include "seamtrack/runtime/latest_slot.hpp"
#include "seamtrack/runtime/pose_history.hpp"
#include "seamtrack/runtime/spsc_queue.hpp"
#include "seamtrack/runtime/supervisor.hpp"

#include <Eigen/Eigenvalues>

#include <array>
#include <atomic>
#include <cstddef>
#include <functional>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

namespace seamtrack::runtime {

// ---------------------------------------------------------------------------------------
// Configuration

/// The start-point search as a pipeline phase (MULTI §3.2.4, Fig. 11; PipelineConfig::search):
/// the motion thread flies the tool from where it stands along +-gamma at speed_mm_s; every
/// frame's stripe length (SeamMsg::stripe_length_px, valid frame or not, 0 without a stripe)
/// at its position s along gamma (the camera origin at the frame's MEASURED pose, dotted with
/// gamma) feeds a StartPointSearch, which turns the robot round or finds the crossing. Past
/// the crossing the seam line is fitted over the valid frames fit_from_mm..fit_to_mm on and
/// evaluated at the crossing (fewer than 3 such frames: the laser's point on the tool's X axis
/// at the standoff path.torch.pitch_mm, the tool at the crossing). The tool's attitude stays.
struct SearchPhaseConfig {
  Vec3 gamma = Vec3::UnitX();     // the scan direction, base frame (any length > 0)
  /// How far from the start pose the robot heads along +-gamma (the scan's ends). Must cover
  /// search.max_travel_mm on either side plus fit_to_mm (default 40 + 8).
  double range_mm = 48;
  double speed_mm_s = 3;
  /// The simulated workpieces' stripe (the plates begin at the seam's start: the stripe
  /// appears and grows past 350 px); a real part's taught threshold and side in its job.
  StartSearchConfig search{350, StartLength::longer, 40, 2, 10};
  double fit_from_mm = 2, fit_to_mm = 6;  // the seam measured this far past the crossing
  /// Not found within this time from the phase's start: FAULT start_not_found. 0: four
  /// scans of the whole range at speed_mm_s plus 10 s.
  double max_time_s = 0;
};

/// What a search found (Pipeline::search_result(), MotionStage::search_result()).
struct SearchResult {
  StartSearchStatus status = StartSearchStatus::forward;  // forward/backward: still searching
  bool done = false;            // the phase ended (found, or FAULT)
  bool fitted = false;          // start_mm from the seam line (false: the laser point fallback)
  Vec3 start_mm = Vec3::Zero(); // the seam's start point, base frame (status found)
  double start_s_mm = 0;        // the crossing's s along gamma (camera origin . gamma)
  int frames = 0;               // frames (with a pose) the search used, the fit's included
  int fit_frames = 0;           // valid frames in the seam line fit
};

struct PipelineConfig {
  // From the cell config (from_cell()).
  config::CellConfig cell;
  extract::Joint joint = extract::Joint::v_groove;
  extract::ExtractorParams extractor;  // the extractor's defaults; line.method from tracking.extraction
  PautaConfig pauta;
  PathBuilderConfig path;
  VelocityLawConfig law;
  double frame_timeout_s = 0.2;
  std::size_t frame_buffers = 8;
  // Pipeline settings (code defaults; docs/pipeline.md).
  double extraction_poll_s = 0.002;  // extraction and planner poll their input this often
  double planner_poll_s = 0.002;
  std::size_t seam_queue = 64;        // extraction -> planner
  std::size_t path_queue = 256;       // planner -> motion
  std::size_t telemetry_queue = 1024; // motion -> an observer (drops are counted, not fatal)
  std::size_t pose_history = 64;      // robot states kept for pose_at (0.5 s at 125 Hz)
  double pose_extrapolation_s = 0.03; // pose_at may extrapolate this far past the newest state
  std::size_t lookahead_capacity = 1024;
  int start_points = 0;               // path points buffered before the approach (0: 2m + 1)
  double approach_max_mm = 150;       // creep at most this far without a path: fault no_seam
  double end_invalid_s = 0.25;        // the seam has ended after invalid frames this long (at least
                                      // 2 frames; 8 at 30 frames/s, 250 at 1000) ...
  double end_gap_mm = 4;              // ... spanning at least this much travel since the last valid one,
  double end_stripe_ratio = 0.5;      // ... each with a stripe shorter than this share of the usual
                                      // (the plates end: the stripe shortens and vanishes)
  double end_extend_max_mm = 10;      // at the plates' end the path goes on along its tangent from the
                                      // last seam point to the measured end (where the laser line
                                      // left the plates at the seam: between the camera's last frame
                                      // whose stripe crossed the seam's pixel and its first that did
                                      // not, SeamMsg::stripe_at_seam), at most this far
  double shortening_stripe_ratio = 0.8; // invalid frames with a stripe shorter than this share of
                                        // the usual may be the plates' end: the supervisor's
                                        // safety.max_invalid_ms does not count them
  double dry_fault_s = 0.5;           // at a standstill on a dry / stale path this long before the end: fault
  std::size_t latency_samples = 1 << 16;  // frame -> command samples kept (preallocated)
  SupervisorConfig supervisor;        // from the cell's safety section
  double stop_ack_timeout_s = 0.2;    // stop(): how long the supervisor has to stop arc and robot
  /// Fault injection (the simulated cell's scripted thread_stall): each thread asks once per
  /// loop with its index (WatchedThread order, then 4 = the supervisor) and the clock time,
  /// and sleeps until the time returned when it is later than now. Empty: never asked.
  std::function<double(int thread, double now_s)> stall_until;
  /// A move instead of tracking (a weld's approach, the transit between welds; issue 9): the
  /// motion thread flies these waypoints (base frame) with a WaypointMove on `law`'s limits,
  /// state MOVING, then FINISHED when in position or FAULT move_failed. The camera and the
  /// robot stay watched by the supervisor (Flag_cam but invalid frames: a move sees no seam;
  /// Flag_R); the arc never goes on. Empty: track the seam.
  std::vector<Transform> move_waypoints;
  WaypointMoveConfig move;
  /// The start-point search instead of tracking (move_waypoints empty): state SEARCHING from
  /// the robot's pose at start, then FINISHED with search_result() found, or FAULT
  /// start_not_found (or move_failed when the robot does not follow). The supervisor watches
  /// the camera and the robot as in a move (JobPhase::moving: invalid frames are expected);
  /// the arc never goes on. The move flown uses `move` with speed_mm_s replaced.
  std::optional<SearchPhaseConfig> search;
  /// Where the weld ends (a job's x1, MULTI Table 1) when that is short of the plates' end:
  /// tracking ends where the measured seam crosses the plane through at_mm normal to
  /// direction (the seam's direction there; any length > 0). The crossing (between the two
  /// measured seam points either side of it) is the last seam point the path builder gets,
  /// so the path ends on it or at most path.downsample_mm short of it; the torch stops
  /// there, FINISHING then FINISHED with the arc off. The plates' end still ends the
  /// weld if it comes first. Nullopt: the weld runs to the plates' end.
  struct WeldEnd {
    Vec3 at_mm = Vec3::Zero();
    Vec3 direction = Vec3::UnitX();
  };
  std::optional<WeldEnd> weld_end;

  /// Everything from the cell config: joint, extraction method, tracking (Pauta, path,
  /// torch angles), the velocity law (tracking and robot limits), camera buffers/timeout.
  /// max_path_age_s is set to cover the planner's latency (docs/pipeline.md).
  static PipelineConfig from_cell(const config::CellConfig& cell);
};

// ---------------------------------------------------------------------------------------
// Messages between the stages (trivially copyable, fixed size)

/// extraction -> planner: one per frame, valid or not.
struct SeamMsg {
  SeamMsg() = default;
  SeamMsg(const SeamMsg&) noexcept = default;  // Eigen members: copying cannot throw
  SeamMsg& operator=(const SeamMsg&) noexcept = default;
  std::uint64_t sequence = 0;  // the camera's frame counter
  double t_s = 0;              // frame time stamp
  bool valid = false;          // a seam point in the base frame
  bool has_pose = false;       // the robot pose at t_s was known
  bool extracted = false;      // the extractor found the joint (valid needs a pose too)
  bool unreadable = false;     // at least half of the columns were screened as corrupt (noise,
                               // a white-out, a torn transfer): not a stripe that has ended
  SeamPoint point;             // base frame (valid only)
  Vec3 camera_mm = Vec3::Zero();  // camera origin at t_s (has_pose)
  /// Where the stripe lies at the joint, base frame (has_joint): a groove's bottom, the seam
  /// point otherwise): where the joint's line (a straight line fitted to its last 8 mm of
  /// triangulated points, this frame's included if it was extracted) meets this frame's
  /// laser plane.
  Vec3 joint_mm = Vec3::Zero();
  bool has_joint = false;
  double stripe_length_px = 0;    // total length of the stripe's segments (valid or not)
  /// Not extracted, and lit where the last good stripe lay and this frame has none
  /// (ExtractionStage::lit_where_stripe_was): glare or a white-out hides the line, so a short
  /// stripe here is not the plates' end. Such frames still do not count toward
  /// safety.max_invalid_ms (a short stripe never does); the path going stale stops them.
  bool blinded = false;
  /// Not extracted, and this frame's stripe still crosses the joint where it is expected
  /// (joint_mm projected into the image, within ExtractionStage::kSeamCols columns and
  /// kSeamRows rows): the joint is still under the laser line. The last frame with it (or
  /// extracted) before one without it is where the laser line left the plates at the seam
  /// (the planner's measured end).
  bool stripe_at_seam = false;
  std::int64_t proc_ns = 0;    // CPU-side processing time of this frame so far (steady_clock)
};

/// planner -> motion.
struct PathMsg {
  /// kSample: a frame for the start-point search (PipelineConfig::search): s_mm, length_px,
  /// and the seam point when seam_valid (point.target's translation unused).
  enum Kind : std::uint8_t { kPoint, kEnd, kSample };
  PathMsg() = default;
  PathMsg(const PathMsg&) noexcept = default;  // Eigen members: copying cannot throw
  PathMsg& operator=(const PathMsg&) noexcept = default;
  Kind kind = kPoint;
  PathPoint point;
  std::int64_t proc_ns = 0;    // extraction + planner time of the frame that released it
  // kSample only.
  double s_mm = 0;             // camera origin at the frame's measured pose, dotted with gamma
  double length_px = 0;        // SeamMsg::stripe_length_px (0: no stripe; < 0: unreadable frame)
  bool seam_valid = false;     // seam_mm holds the frame's seam point (base frame)
  Vec3 seam_mm = Vec3::Zero();
};

enum class PipelineState : std::uint8_t {
  idle,       // not started
  approach,   // moving onto the seam: creeping until the buffer holds enough points, then to the first target
  tracking,   // the first target was reached: following the seam
  finishing,  // the seam's end was seen: running the buffer out
  finished,   // stopped at the last target (a move: in position at its last waypoint)
  fault,      // stopped; see PipelineFault
  moving,     // a move (PipelineConfig::move_waypoints): flying the waypoints, arc off
  searching,  // the start-point search (PipelineConfig::search): scanning along gamma, arc off
};
// "IDLE", "APPROACH", "TRACKING", "FINISHING", "FINISHED", "FAULT", "MOVING", "SEARCHING"
const char* to_string(PipelineState s);

enum class PipelineFault : std::uint8_t {
  none,
  camera_disconnected,
  robot_link_lost,
  no_seam_found,     // approach_max_mm crept without a usable path
  seam_lost,         // stopped on a dry or stale path before the seam's end
  rt_setup_failed,   // realtime.policy enforce and a thread's set-up was refused
  safety_stop,       // the supervisor stopped the job (its reason: Pipeline::fault_info())
  move_failed,       // a move did not come into position (WaypointMove failed: not in
                     // position after its settles, or no fresh robot pose)
  start_not_found,   // the start-point search gave up (StartPointSearch not_found / no_stripe,
                     // or PipelineConfig::search's time bound)
};
const char* to_string(PipelineFault f);  // snake_case names as above

/// motion -> observer, one per control cycle.
struct CycleSample {
  CycleSample() = default;
  CycleSample(const CycleSample&) noexcept = default;  // Eigen members: copying cannot throw
  CycleSample& operator=(const CycleSample&) noexcept = default;
  double t_s = 0;
  PipelineState state = PipelineState::idle;
  MotionStatus status = MotionStatus::buffer_dry;
  std::uint8_t limits = 0;
  bool have_state = false;
  Transform tool = Transform::Identity();  // measured tool pose used this cycle
  Twist command;                           // as sent
  int popped = 0;
  int pushed = 0;                          // path points added to the buffer this cycle
  bool have_target = false;
  Transform target = Transform::Identity();  // the current (front) target
  Vec3 newest_target_mm = Vec3::Zero();      // the newest target in the buffer (pushed > 0)
  std::size_t buffer_size = 0;
  double lookahead_mm = 0;
};

/// The newest points of a line (base frame) in a fixed ring: where the line ends and which
/// way it runs there. No allocation.
template <int N>
class PointRing {
 public:
  /// Adds p; with min_spacing_mm > 0, p replaces the newest point instead while it is closer
  /// than that to the one before (so the ring spans millimetres, whatever the frame rate).
  void push(const Vec3& p, double min_spacing_mm = 0) noexcept {
    if (n_ >= 2 && min_spacing_mm > 0 && (p - at(1)).norm() < min_spacing_mm) {
      pts_[index(0)] = p;
      return;
    }
    pts_[static_cast<std::size_t>(head_)] = p;
    head_ = (head_ + 1) % N;
    n_ = n_ < N ? n_ + 1 : N;
  }
  int size() const noexcept { return n_; }
  /// back = 0: the newest (size() > back).
  const Vec3& at(int back) const noexcept { return pts_[index(back)]; }
  /// The unit chord to the newest point from the first one span_mm or more behind it (the
  /// oldest if none is); nullopt with fewer than two points or a chord under 0.5 mm.
  std::optional<Vec3> end_direction(double span_mm) const noexcept {
    if (n_ < 2) return std::nullopt;
    int k = 1;
    while (k + 1 < n_ && (at(0) - at(k)).norm() < span_mm) ++k;
    const Vec3 chord = at(0) - at(k);
    if (!(chord.norm() > 0.5) || !chord.allFinite()) return std::nullopt;
    return chord.normalized();
  }
  /// The straight line fitted (least squares, principal axis) to the points within span_mm of
  /// the newest: a point on it (their centroid) and its unit direction toward the newest;
  /// false with fewer than three points or a span under 0.5 mm. One point off by a pixel at
  /// the plates' end moves it by a share, where it turns a chord.
  bool fit_line(double span_mm, Vec3& point, Vec3& direction) const noexcept {
    if (n_ < 3) return false;
    int k = 1;
    while (k + 1 < n_ && (at(0) - at(k)).norm() < span_mm) ++k;
    const Vec3 chord = at(0) - at(k);
    if (!(chord.norm() > 0.5) || !chord.allFinite()) return false;
    Vec3 c = Vec3::Zero();
    for (int i = 0; i <= k; ++i) c += at(i);
    c /= static_cast<double>(k + 1);
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (int i = 0; i <= k; ++i) cov += (at(i) - c) * (at(i) - c).transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
    Vec3 d = es.eigenvectors().col(2);
    if (d.dot(chord) < 0) d = -d;
    if (!d.allFinite() || !c.allFinite()) return false;
    point = c;
    direction = d.normalized();
    return true;
  }

 private:
  std::size_t index(int back) const noexcept { return static_cast<std::size_t>((head_ - 1 - back + 2 * N) % N); }
  std::array<Vec3, static_cast<std::size_t>(N)> pts_{};
  int head_ = 0, n_ = 0;
};

// ---------------------------------------------------------------------------------------
// Stages (no threads; each is driven by its thread, or by a test / benchmark)

class ExtractionStage {
 public:
  /// width x height: the camera's frames (its ROI); roi_x/roi_y shift the intrinsics.
  ExtractionStage(const PipelineConfig& cfg, int width, int height);
  /// One frame -> one message (seam point in the base frame with the pose at the frame time).
  SeamMsg process(const Frame& frame, PoseHistory& poses) noexcept;
  const extract::ExtractResult& last() const noexcept { return *last_; }
  /// camera.auto_exposure: whether the stage steps the exposure, and the exposure it wants
  /// the camera at (camera.exposure_us until the glare saturates beside the stripe).
  bool auto_exposure() const noexcept { return auto_exposure_; }
  double exposure_s() const noexcept { return exposure_.exposure_s(); }

  static constexpr int kBlindSamples = 64;     // points kept along the last good stripe
  static constexpr int kBlindGray = 230;       // "lit": this gray or more within kBlindRows
  static constexpr int kBlindRows = 4;         // rows either side of the sampled point
  static constexpr double kBlindLitShare = 0.9;
  static constexpr int kSeamCols = 2;          // SeamMsg::stripe_at_seam: columns either side
  static constexpr int kSeamRows = 8;          // and rows from where the joint is expected
  static constexpr int kJointPoints = 32;      // the joint's last points kept (base frame),
  static constexpr double kJointSpacingMm = 0.25;  // this far apart (8 mm of joint)
  static constexpr double kJointFitMm = 8.0;       // the joint continued: a line fitted over this

 private:
  /// Whether the frame is lit where the last good stripe was and `line` (this frame's, may
  /// be null) has none: at least half of the samples missing, kBlindLitShare of those lit.
  bool lit_where_stripe_was(const GrayView& view, const extract::CenterLine* line) const noexcept;
  /// Where the joint is under this frame's laser plane (base frame): the line fitted to the
  /// joint's last kJointFitMm of points, met with the plane; nullopt with fewer than three
  /// points, or when the plane is more than kJointAheadMm beyond the newest of them.
  std::optional<Vec3> expected_joint_mm(const LaserPlane& laser) const noexcept;
  static constexpr double kJointAheadMm = 30;

  SensorModel sensor_;
  extract::Extractor extractor_;
  double max_extrapolation_s_;
  const extract::ExtractResult* last_ = nullptr;
  // Points of the last extracted frame's stripe (column, row), spread along it.
  std::array<std::array<std::int32_t, 2>, kBlindSamples> stripe_samples_{};
  int stripe_sample_count_ = 0;
  Vec2 last_seam_px_ = Vec2::Zero();  // the last extracted frame's seam pixel
  bool have_seam_px_ = false;
  // Where the stripe lay at the joint (a groove's bottom, the seam point otherwise) in the
  // last extracted frames with a pose, base frame, kJointSpacingMm apart.
  PointRing<kJointPoints> joint_mm_;
  bool auto_exposure_ = false;
  int beside_px_ = 12;
  extract::ExposureControl exposure_;
};

class PlannerStage {
 public:
  explicit PlannerStage(const PipelineConfig& cfg);
  /// One message in; path points (and at the seam's end an end marker) out. Returns the
  /// number of messages pushed (a full queue drops and counts).
  int process(const SeamMsg& m, SpscQueue<PathMsg>& out, std::int64_t proc_ns) noexcept;
  /// End of the seam now (the points ran out): flush Pauta and the path builder, send end.
  int finish(SpscQueue<PathMsg>& out, std::int64_t proc_ns) noexcept;
  bool ended() const noexcept { return ended_; }
  /// Invalid frames in a row whose stripe was not shortening toward the seam's end (what the
  /// supervisor's safety.max_invalid_ms is about).
  int invalid_in_a_row() const noexcept { return invalid_all_; }
  const PautaStats& pauta_stats() const noexcept { return pauta_.stats(); }
  const PathBuilderStats& path_stats() const noexcept { return builder_.stats(); }

 private:
  int drain(SpscQueue<PathMsg>& out, std::int64_t proc_ns) noexcept;
  bool search_ = false;        // PipelineConfig::search: forward search samples only
  Vec3 gamma_ = Vec3::UnitX();
  PautaFilter pauta_;
  PathBuilder builder_;
  int end_invalid_frames_;     // end_invalid_s at the camera's rate
  double end_gap_mm_, end_stripe_ratio_, shortening_ratio_;
  std::optional<PipelineConfig::WeldEnd> weld_end_;  // direction normalised
  SeamPoint last_point_;       // the last valid seam point (the weld end's crossing)
  bool have_valid_ = false, ended_ = false;
  /// At the plates' end (finish from process()): the path on from its newest point, along its
  /// tangent (a unit direction), length_mm to where the laser plane left the joint (at most
  /// end_extend_max_mm). False: no such point, or not past the newest.
  struct EndLine {
    Vec3 from = Vec3::Zero(), direction = Vec3::UnitX();
    double length_mm = 0, t_s = 0;
  };
  bool measured_end(EndLine& c) const noexcept;
  /// finish(); to_measured_end (the plates' end, from process()): the path goes on to
  /// measured_end() first.
  int end(SpscQueue<PathMsg>& out, std::int64_t proc_ns, bool to_measured_end) noexcept;
  double end_extend_max_mm_;
  double downsample_mm_;
  PathPoint last_emitted_;      // the newest path point sent
  bool have_emitted_ = false;
  // The newest path points' positions (ring, one per down-sampling step: the same span in
  // millimetres at any frame rate): the path's tangent at its end.
  static constexpr int kRecent = 12;
  PointRing<kRecent> recent_;
  // SeamMsg::joint_mm of the last frame whose stripe crossed the joint, and the time of the
  // first after it that did not: the laser plane has left the joint's line there.
  Vec3 last_long_joint_ = Vec3::Zero();
  double first_short_t_s_ = 0;
  bool have_long_joint_ = false, have_first_short_ = false;
  int invalid_run_ = 0;        // invalid frames in a row with a short stripe
  int invalid_all_ = 0;        // invalid frames in a row with a full stripe
  double stripe_px_ = 0;       // running mean of the stripe length of valid frames
  Vec3 last_valid_camera_ = Vec3::Zero();
};

class MotionStage {
 public:
  explicit MotionStage(const PipelineConfig& cfg);
  /// One control cycle at now_s: takes the queued path points, steps the state machine and
  /// the velocity law, and returns the command to send (finite, within the limits).
  /// state: the newest robot state (nullptr when there is none yet). Fills `sample`.
  /// proc_ns_out: the processing time carried by the newest path point taken this cycle
  /// (-1 when none was taken).
  Twist cycle(double now_s, const hal::RobotState* state, SpscQueue<PathMsg>& in, CycleSample& sample,
              std::int64_t& proc_ns_out) noexcept;
  PipelineState state() const noexcept { return state_; }
  PipelineFault fault() const noexcept { return fault_; }
  /// External faults (camera, robot link, RT set-up): stop (decelerate) and latch.
  void set_fault(PipelineFault f) noexcept;
  const LookaheadBuffer& buffer() const noexcept { return buffer_; }
  std::uint64_t buffer_refused() const noexcept { return buffer_refused_; }
  /// The start-point search's result (PipelineConfig::search; done once FINISHED or FAULT).
  const SearchResult& search_result() const noexcept { return result_; }

 private:
  void search_sample(const PathMsg& m) noexcept;       // one kSample (SEARCHING)
  void search_head_to(double s_cam_mm) noexcept;       // re-target the move: the camera at s
  void search_end() noexcept;                          // found and measured: the result
  Transform search_tool_at(double s_cam_mm) const noexcept;
  Twist guard(const Twist& want) noexcept;  // finite, speed and acceleration limits
  Twist brake() noexcept;                   // one cycle of deceleration toward zero
  VelocityLaw law_;
  LookaheadBuffer buffer_;
  std::optional<WaypointMove> move_;  // a move (cfg.move_waypoints), started in the constructor
  double travel_speed_, max_v_, max_w_, dv_, dw_;
  std::size_t start_points_;
  double approach_max_mm_, dry_fault_s_, state_timeout_s_, max_path_age_s_;
  PipelineState state_ = PipelineState::approach;
  PipelineFault fault_ = PipelineFault::none;
  bool end_seen_ = false, law_active_ = false, have_start_ = false;
  Vec3 start_mm_ = Vec3::Zero();
  double still_since_s_ = -1;
  Twist last_;
  std::uint64_t buffer_refused_ = 0;
  // The start-point search (cfg.search).
  std::optional<SearchPhaseConfig> search_cfg_;
  std::optional<StartPointSearch> search_;
  SearchResult result_;
  Transform tool_T_camera_ = Transform::Identity();
  Vec3 gamma_ = Vec3::UnitX();
  Vec3 laser_in_tool_ = Vec3::Zero();
  Transform search_start_ = Transform::Identity();  // the tool at the phase's start
  double search_s0_ = 0;        // the camera origin's s there
  double search_t0_ = -1;       // clock time of the phase's start
  double search_limit_s_ = 0;
  int search_dir_ = 0;
  bool search_found_ = false;
  double fit_n_ = 0, fit_sx_ = 0, fit_sxx_ = 0;
  Vec3 fit_sy_ = Vec3::Zero(), fit_sxy_ = Vec3::Zero();
};

// ---------------------------------------------------------------------------------------
// How the pipeline's threads join the clock

/// One thread's membership of the clock: enter() first thing in the thread, leaving in the
/// destructor (in the thread).
class ThreadBinding {
 public:
  virtual ~ThreadBinding() = default;
  virtual void enter() = 0;
};

class ThreadBinder {
 public:
  virtual ~ThreadBinder() = default;
  /// Called by the spawning thread, in stage order, before the thread is started.
  virtual std::unique_ptr<ThreadBinding> reserve(std::string_view name) = 0;
};

/// For hal::WallClock: threads need not join anything.
class FreeThreads final : public ThreadBinder {
 public:
  std::unique_ptr<ThreadBinding> reserve(std::string_view name) override;
};

class LockstepClock;
/// For LockstepClock: every thread is a participant (reserved in stage order).
class LockstepThreads final : public ThreadBinder {
 public:
  explicit LockstepThreads(LockstepClock& clock) : clock_(clock) {}
  std::unique_ptr<ThreadBinding> reserve(std::string_view name) override;

 private:
  LockstepClock& clock_;
};

// ---------------------------------------------------------------------------------------
// The pipeline

struct PipelineMetrics {
  std::uint64_t frames = 0;          // frames grabbed
  std::uint64_t frames_valid = 0;    // frames with a seam point in the base frame
  std::uint64_t frames_no_pose = 0;  // valid extraction, but no robot pose at the frame time
  std::uint64_t grab_timeouts = 0, grab_errors = 0;
  std::uint64_t pool_exhausted = 0;  // frames grabbed into the spare buffer and dropped
  std::uint64_t seam_queue_drops = 0, path_queue_drops = 0, telemetry_drops = 0;
  std::uint64_t buffer_refused = 0;  // path points the look-ahead buffer refused
  std::uint64_t outliers_rejected = 0, seam_points_accepted = 0;
  std::uint64_t path_points = 0;
  std::uint64_t commands = 0, command_errors = 0;  // send_twist not ok
  std::uint64_t control_overruns = 0, control_skipped = 0;
  double control_max_late_s = 0;
  std::uint64_t exposure_changes = 0, exposure_errors = 0;  // camera.auto_exposure's set_exposure calls
  double exposure_min_s = 0;  // the shortest exposure set (camera.exposure_us when never changed)
  /// CPU time each thread used (CLOCK_THREAD_CPUTIME_ID), in the order capture (the simulated
  /// camera renders there), extraction, planner, motion, supervisor; set when the thread
  /// ends, so complete after stop() (0 before).
  std::array<double, 5> thread_cpu_s{};
  std::uint64_t queue_drops() const { return seam_queue_drops + path_queue_drops + pool_exhausted; }
};

/// Frame -> command processing times (the stages' own time for the frames that reached a
/// command, not the waits in the queues or for the next control cycle): how many, and their
/// median, 99th percentile (nearest rank) and maximum.
struct LatencySummary {
  std::size_t samples = 0;
  double p50_ms = 0, p99_ms = 0, max_ms = 0;
};
LatencySummary summarise_latency(std::vector<std::int64_t> samples_ns);

/// Where the arc burned along the measured path (Pipeline::weld_progress(); the daemon's
/// status "weld"): what a cell without ground truth can say about one weld.
struct WeldProgress {
  bool started = false;     // the arc has gone on
  bool ended = false;       // ... and off again
  double start_gap_mm = 0;  // from the path's first target (the measured start) to the tool when the arc went
                            // on, along the path's travel direction there (negative: before it)
  double end_gap_mm = 0;    // from the tool to the newest target along the path, when the arc went off
                            // (0 at the measured end; after a fault: the measured path left, a lower bound)
  double welded_mm = 0;     // the tool's travel with the arc on (in steps of at least 1 mm)
};

/// motion -> supervisor: the newest command sent, plain numbers (a seqlock slot).
struct CommandSnapshot {
  double t_s = 0;
  double v[3] = {0, 0, 0}, w[3] = {0, 0, 0};
  std::uint8_t status = 0;  // hal::CommandStatus
  std::uint8_t state = 0;   // PipelineState
  std::uint32_t buffer = 0;
  std::uint64_t cycle = 0;
  bool halted = false;      // the motion thread saw the halt and sent zero
};

/// What the supervisor latched (complete once Pipeline::fault_latched() is true).
struct FaultInfo {
  SafetyFault reason = SafetyFault::none;
  PipelineFault tracking = PipelineFault::none;  // reason tracking_fault: the pipeline's own fault
  WatchedThread thread = WatchedThread::capture; // reason heartbeat_missed: which thread
  bool supervisor_thread = false;                // heartbeat_missed: it was the supervisor itself
  double detected_s = 0;       // clock time of the supervisor cycle that saw it
  double arc_off_s = 0;        // clock time the arc-off command was sent
  double robot_stop_s = 0;     // clock time the robot's stop was sent
  double arc_off_after_ms = 0; // steady-clock time from detection to arc_off() returned
  double robot_stop_after_ms = 0;
  bool arc_was_on = false;
  bool by_supervisor = true;   // false: stop() had to do it (the supervisor did not answer)
  /// The reason's name; for tracking_fault the pipeline's own (seam_lost, no_seam_found, ...).
  const char* name() const;
  /// "Flag_cam: camera_timeout", "other: heartbeat_missed (the planner thread)", ...
  std::string detail() const;
};

/// The supervisor's view, for status reports (any thread).
struct SafetyStatus {
  bool arc_on = false;
  bool latched = false;
  double last_beat_s = -1;    // the supervisor's own heartbeat (clock)
  double deviation_mm = 0, deviation_deg = 0;
  std::uint64_t cycles = 0;
};

class Pipeline {
 public:
  /// Start-up: allocates everything. Throws std::invalid_argument on a bad configuration.
  /// The supervisor thread owns the welder (arc on when tracking, off at the end and first
  /// on any fault) and the robot's stop.
  Pipeline(const PipelineConfig& cfg, hal::Clock& clock, hal::Camera& camera, hal::Robot& robot,
           hal::Welder& welder);
  ~Pipeline();
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;

  /// Starts the five threads (binder.reserve() in order capture, extraction, planner,
  /// motion, supervisor). The camera must be open and started, the robot and the welder
  /// connected.
  void start(ThreadBinder& binder);
  /// A clean stop: the supervisor switches the arc off and stops the robot (or, when it does
  /// not answer within stop_ack_timeout_s, this thread does), then every thread is asked to
  /// stop and joined. Bounded in time. Must not be called from a lockstep participant.
  void stop();

  /// FAULT as soon as the supervisor latched, else the motion stage's state.
  PipelineState state() const noexcept {
    return fault_latched() ? PipelineState::fault : state_.load(std::memory_order_acquire);
  }
  PipelineFault fault() const noexcept { return fault_.load(std::memory_order_acquire); }
  /// The supervisor latched a fault (a clean stop is not a fault).
  bool fault_latched() const noexcept { return latched_.load(std::memory_order_acquire) == 1; }
  /// What was latched; meaningful when fault_latched().
  FaultInfo fault_info() const noexcept;
  SafetyStatus safety() const noexcept;
  /// The supervisor's cycles before the latch, oldest first (complete once latched or
  /// stopped; for the log).
  std::vector<FlightRecord> flight_record() const;
  /// The newest valid seam point in the base frame (false: none yet).
  bool last_seam_point(Vec3& out) const noexcept;
  /// Where the arc burned along the measured path so far (any thread; approximate while running).
  WeldProgress weld_progress() const noexcept;
  /// Frame -> command processing time of the newest command that carried a new path point,
  /// and the largest so far (ms; 0 before the first). Any thread.
  double last_latency_ms() const noexcept;
  double max_latency_ms() const noexcept;
  /// The supervisor beat within safety.heartbeat_timeout_ms of now (or has not started yet).
  bool supervisor_alive(double now_s) const noexcept;
  /// The supervisor's supervisor (the daemon's main loop, the simulator's evaluator): when
  /// supervisor_alive() is false, arc off and robot stop from the calling thread, latched as
  /// heartbeat_missed of the supervisor. Returns true when this call latched it.
  bool emergency_stop(double now_s) noexcept;
  bool done() const noexcept {
    const PipelineState s = state();
    return s == PipelineState::finished || s == PipelineState::fault;
  }
  /// The start-point search's result (PipelineConfig::search): `done` and the answer once the
  /// motion stage is FINISHED or FAULT (any thread); before that status forward/backward.
  SearchResult search_result() const noexcept;
  /// The latest robot state the motion thread saw (any thread).
  const LatestSlot<hal::RobotState>& robot_state() const noexcept { return robot_slot_; }
  /// One sample per control cycle for an observer (single consumer).
  SpscQueue<CycleSample>& telemetry() noexcept { return telemetry_; }
  /// Counters; complete after stop(), approximate while running.
  PipelineMetrics metrics() const;
  /// Frame -> command processing times (ns), after stop().
  std::vector<std::int64_t> latency_samples_ns() const;
  /// The same summarised (summarise_latency), after stop().
  LatencySummary latency() const;

 private:
  void capture_main(std::unique_ptr<ThreadBinding> b);
  void extraction_main(std::unique_ptr<ThreadBinding> b);
  void planner_main(std::unique_ptr<ThreadBinding> b);
  void motion_main(std::unique_ptr<ThreadBinding> b);
  void supervisor_main(std::unique_ptr<ThreadBinding> b);
  bool setup_rt(const char* name, const config::ThreadConfig& t);
  void external_fault(PipelineFault f) noexcept;
  void beat(WatchedThread t) noexcept;
  void maybe_stall(int thread) noexcept;
  /// The reaction: arc off, halt and stop the robot, record. Returns the info written.
  void react(SafetyFault reason, double detected_s, std::int64_t detected_ns, bool by_supervisor,
             bool supervisor_thread = false) noexcept;


  PipelineConfig cfg_;
  hal::Clock& clock_;
  hal::Camera& camera_;
  hal::Robot& robot_;
  hal::Welder& welder_;
  FramePool pool_;
  hal::Image8 spare_;  // grabbed into when the pool is exhausted (the frame is dropped)
  SpscQueue<SeamMsg> seam_q_;
  SpscQueue<PathMsg> path_q_;
  SpscQueue<CycleSample> telemetry_;
  LatestSlot<hal::RobotState> robot_slot_;
  PoseHistory poses_;
  ExtractionStage extraction_;
  PlannerStage planner_;
  MotionStage motion_;
  std::vector<std::int64_t> latency_ns_;  // motion thread only; reserved at start-up
  std::atomic<bool> stop_{false};
  std::atomic<PipelineState> state_{PipelineState::idle};
  SearchResult search_result_;           // motion thread, written before state_ turns terminal
  std::atomic<std::uint8_t> search_status_{0};  // StartSearchStatus while searching
  std::atomic<PipelineFault> fault_{PipelineFault::none};
  std::atomic<PipelineFault> external_fault_{PipelineFault::none};
  // Counters (each written by one thread).
  std::atomic<std::uint64_t> frames_{0}, frames_valid_{0}, frames_no_pose_{0}, grab_timeouts_{0}, grab_errors_{0},
      pool_exhausted_{0}, outliers_{0}, accepted_{0}, path_points_{0}, commands_{0}, command_errors_{0},
      overruns_{0}, skipped_{0}, buffer_refused_{0};
  std::atomic<std::uint64_t> exposure_changes_{0}, exposure_errors_{0};  // capture thread
  std::atomic<double> exposure_want_s_{0};  // extraction -> capture (camera.auto_exposure)
  std::atomic<double> exposure_min_s_{0};   // capture thread
  std::array<std::atomic<double>, 5> thread_cpu_s_{};  // each thread, at its end
  // WeldProgress, written by the motion thread.
  std::atomic<bool> weld_started_{false}, weld_ended_{false};
  std::atomic<double> weld_start_gap_mm_{0}, weld_end_gap_mm_{0}, welded_mm_{0};
  std::atomic<double> max_late_s_{0};
  // Health signals for the supervisor (each written by one thread).
  std::array<std::atomic<double>, static_cast<std::size_t>(WatchedThread::count)> beats_{};
  std::atomic<double> last_frame_s_{-1};
  std::atomic<int> camera_errors_{0};
  std::atomic<bool> camera_gone_{false};
  std::atomic<int> invalid_run_{0};
  LatestSlot<CommandSnapshot> command_slot_;
  std::atomic<double> seam_xyz_[3] = {0, 0, 0};
  std::atomic<bool> have_seam_{false};
  // The supervisor.
  SupervisorLogic logic_;
  std::atomic<bool> halt_{false};        // motion: send zero twists only
  std::atomic<bool> stop_request_{false};
  std::atomic<int> latched_{0};          // 0 running, 1 fault latched, 2 clean stop done
  std::atomic<bool> reacting_{false};    // one reaction only (supervisor or stop())
  std::atomic<bool> arc_on_{false};
  std::atomic<double> sup_beat_{-1};
  std::atomic<std::int64_t> last_latency_ns_{0}, max_latency_ns_{0};
  std::atomic<std::uint64_t> sup_cycles_{0};
  std::atomic<double> dev_mm_{0}, dev_deg_{0};
  FaultInfo info_;                       // written once by the reaction, before latched_
  std::atomic<bool> threads_running_{false};
  std::vector<std::thread> threads_;
};

}  // namespace seamtrack::runtime
