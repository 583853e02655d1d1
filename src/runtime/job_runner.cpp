#include "seamtrack/runtime/job_runner.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace seamtrack::runtime {

Transform scan_pose(const config::CellConfig& cell, const Mat3& posture, const Vec3& point, double standoff_mm) {
  const double look_ahead = config::laser_look_ahead_mm(cell, standoff_mm).value_or(0.0);
  return make_transform(posture, point - posture * Vec3(look_ahead, 0, standoff_mm));
}

const char* to_string(JobStep s) {
  switch (s) {
    case JobStep::move: return "move";
    case JobStep::search: return "search";
    case JobStep::to_start: return "to_start";
    case JobStep::track: return "track";
  }
  return "?";
}

namespace {

double standoff_mm(const config::CellConfig& cell, const JobWeldPlan& w) {
  return w.torch ? w.torch->pitch_mm : cell.tracking.pitch_mm;
}

}  // namespace

void apply_weld_tracking(PipelineConfig& pc, const JobWeldPlan& w, double blend_mm) {
  if (w.torch) pc.path.torch = *w.torch;
  if (w.posture_change) {
    pc.path.change_point_mm = w.posture_change->at_mm;  // where the path passes x_m
    pc.path.torch_after = w.posture_change->after;
    pc.path.change_blend_mm = blend_mm;
  }
  // The end plane's normal from the plan (x1 - x0, more than 1 mm: checked at start-up), not
  // from the found start, which on a short weld could lie anywhere the search reached.
  if (w.planned_end_mm)
    pc.weld_end = PipelineConfig::WeldEnd{*w.planned_end_mm, (*w.planned_end_mm - w.planned_start_mm).normalized()};
}

JobRunner::JobRunner(const config::CellConfig& cell, hal::Clock& clock, hal::Camera& camera, hal::Robot& robot,
                     hal::Welder& welder, std::vector<JobWeldPlan> welds, JobRunnerConfig config, Starter starter)
    : cell_(cell),
      clock_(clock),
      camera_(camera),
      robot_(robot),
      welder_(welder),
      welds_(std::move(welds)),
      cfg_(std::move(config)),
      starter_(std::move(starter)),
      found_(welds_.size()) {
  if (welds_.empty()) throw std::invalid_argument("the job has no welds");
  for (const JobWeldPlan& w : welds_) {
    const std::string name = w.name.empty() ? "a weld" : w.name;
    if (!w.scan_direction.allFinite() || !(w.scan_direction.norm() > 0))
      throw std::invalid_argument(name + ": the scan direction is zero or not finite");
    if (!w.planned_start_mm.allFinite() || !w.start_posture.allFinite())
      throw std::invalid_argument(name + ": the planned start or the start posture is not finite");
    if (w.planned_end_mm && !(w.planned_end_mm->allFinite() && (*w.planned_end_mm - w.planned_start_mm).norm() > 1.0))
      throw std::invalid_argument(name + ": the planned end x1 is not finite or within 1 mm of the start x0");
  }
  if (!config::laser_look_ahead_mm(cell_).has_value())
    throw std::invalid_argument("the laser plane does not cut the tool's X axis: no scan pose to put the laser on x0");
  if (!starter_) {
    starter_ = [](Pipeline& p) {
      FreeThreads free;
      p.start(free);
    };
  }
}

JobRunner::~JobRunner() { stop(); }

PipelineConfig JobRunner::phase_config(std::size_t i, JobStep step, const Transform& from) const {
  const JobWeldPlan& w = welds_.at(i);
  config::CellConfig cell = cell_;
  cell.joint.type = w.joint;
  PipelineConfig pc = PipelineConfig::from_cell(cell);
  if (w.torch) pc.path.torch = *w.torch;
  const double pitch = standoff_mm(cell_, w);
  if (step == JobStep::move) {
    const Transform scan = scan_pose(cell_, w.start_posture, w.planned_start_mm, pitch);
    // transit_waypoints ends on the approach point above the scan pose (eq. 25); the scan
    // pose itself is reached from there along the torch axis.
    pc.move_waypoints = transit_waypoints(from, scan, cfg_.transit);
    pc.move_waypoints.push_back(scan);
    pc.move.speed_mm_s = std::min(cfg_.move_speed_mm_s, pc.law.max_speed_mm_s);
  } else if (step == JobStep::search) {
    SearchPhaseConfig sp = cfg_.search_phase;
    sp.gamma = w.scan_direction.normalized();
    pc.search = sp;
  } else if (step == JobStep::to_start) {
    // Straight back (or on) along the seam: the laser on the found start, the torch at the
    // start posture, the robot then where tracking expects the seam to begin.
    pc.move_waypoints = {scan_pose(cell_, w.start_posture, found_.at(i).value_or(w.planned_start_mm), pitch)};
    pc.move.speed_mm_s = std::min(cfg_.move_speed_mm_s, pc.law.max_speed_mm_s);
  } else {
    apply_weld_tracking(pc, w, cfg_.posture_blend_mm);
  }
  if (cfg_.tweak) cfg_.tweak(pc);
  return pc;
}

bool JobRunner::start_phase(std::size_t i, JobStep step) {
  Transform from = Transform::Identity();
  if (step == JobStep::move || step == JobStep::to_start) {
    // Where the robot is now: the move's first waypoints lift off from there.
    hal::RobotState rs;
    if (!robot_.latest_state(rs) || !rs.base_T_tool.matrix().allFinite()) {
      const double now = clock_.now_s();
      if (waiting_since_s_ < 0) waiting_since_s_ = now;
      if (now - waiting_since_s_ < cfg_.robot_state_timeout_s) return true;  // again next turn
      char within[32];
      std::snprintf(within, sizeof within, "%.1f", cfg_.robot_state_timeout_s);
      error_ = welds_[i].name + ": no robot state within " + within + " s to fly the move from";
      return false;
    }
    waiting_since_s_ = -1;
    from = rs.base_T_tool;
  }
  std::unique_ptr<Pipeline> p;
  try {
    p = std::make_unique<Pipeline>(phase_config(i, step, from), clock_, camera_, robot_, welder_);
  } catch (const std::exception& e) {
    error_ = welds_[i].name + " (" + to_string(step) + "): " + e.what();
    return false;
  }
  starter_(*p);
  pipeline_ = std::move(p);
  weld_ = i;
  step_ = step;
  JobPhaseReport r;
  r.weld = i;
  r.step = step;
  r.state = pipeline_->state();
  r.started_s = clock_.now_s();
  phases_.push_back(r);
  return true;
}

void JobRunner::close_phase() {
  if (!pipeline_) return;
  pipeline_->stop();
  JobPhaseReport& r = phases_.back();
  const PipelineState s = pipeline_->state();
  r.state = s;
  r.ended_s = clock_.now_s();
  r.metrics = pipeline_->metrics();
  r.latency = pipeline_->latency();
  if (r.step == JobStep::track) r.weld_progress = pipeline_->weld_progress();
  if (s == PipelineState::fault) {
    const FaultInfo fi = pipeline_->fault_info();
    r.fault = fi.name();
    r.fault_detail = fi.detail();
  }
  if (r.step == JobStep::search && s == PipelineState::finished) {
    const SearchResult sr = pipeline_->search_result();
    if (sr.status == StartSearchStatus::found) {
      r.found_start_mm = sr.start_mm;
      found_.at(r.weld) = sr.start_mm;
    }
  }
}

JobStep JobRunner::next_step(JobStep s) const {
  switch (s) {
    case JobStep::move: return cfg_.search ? JobStep::search : JobStep::track;
    case JobStep::search: return JobStep::to_start;
    case JobStep::to_start: return JobStep::track;
    case JobStep::track: return JobStep::move;
  }
  return JobStep::move;
}

JobRunner::Status JobRunner::poll() {
  if (status_ != Status::running || stopped_) return status_;
  if (!pipeline_) {
    if (begun_ && waiting_since_s_ < 0) return status_;  // between phases only inside poll()
    begun_ = true;
    if (!start_phase(weld_, step_)) status_ = Status::failed;
    return status_;
  }
  Pipeline& p = *pipeline_;
  const PipelineState s = p.state();
  JobPhaseReport& r = phases_.back();
  r.state = s;
  if (s == PipelineState::fault) {
    // A tracking fault shows as FAULT as soon as a stage raises it; the supervisor reacts on
    // its next cycle (arc off, robot stop, latch). The job ends when that latch is there, so
    // that it always ends latched with the fault named (seen: polled in between under load,
    // the job ended "FAULT (other: none)", unlatched); if the latch does not come within
    // kLatchWait_s, the job ends anyway (stop() then turns the arc off).
    if (!p.fault_latched()) {
      if (fault_seen_s_ < 0) fault_seen_s_ = clock_.now_s();
      if (clock_.now_s() - fault_seen_s_ < kLatchWait_s) return status_;
    }
    const FaultInfo fi = p.fault_info();
    r.fault = fi.name();
    r.fault_detail = fi.detail();
    status_ = Status::failed;  // latched in that pipeline until stop()
    return status_;
  }
  fault_seen_s_ = -1;
  if (s != PipelineState::finished) return status_;
  // The phase is done: the next one, on the same backends.
  close_phase();
  pipeline_.reset();
  const std::size_t next_weld = step_ == JobStep::track ? weld_ + 1 : weld_;
  const JobStep step = next_step(step_);
  if (next_weld >= welds_.size()) {
    status_ = Status::finished;
    return status_;
  }
  if (step == JobStep::to_start && !found_.at(next_weld)) {
    error_ = welds_[next_weld].name + ": the search FINISHED without a start";
    status_ = Status::failed;
    return status_;
  }
  weld_ = next_weld;
  step_ = step;
  if (!start_phase(next_weld, step)) status_ = Status::failed;
  return status_;
}

std::size_t JobRunner::welds_finished() const {
  return static_cast<std::size_t>(std::count_if(phases_.begin(), phases_.end(), [](const JobPhaseReport& r) {
    return r.step == JobStep::track && r.state == PipelineState::finished;
  }));
}

void JobRunner::stop() {
  if (stopped_) return;
  stopped_ = true;
  if (pipeline_) close_phase();
}

}  // namespace seamtrack::runtime
