#pragma once
// A job file's weld where the localisation put it, as the job runner plans it (seamtrackd
// --job, seamtrack sim --job). Header-only: both programs include it.
#include "seamtrack/job/job.hpp"
#include "seamtrack/locate/locate.hpp"
#include "seamtrack/runtime/job_runner.hpp"

namespace seamtrack::programs {

inline runtime::JobWeldPlan plan_weld(const job::Weld& w, const locate::WeldInBase& placed) {
  runtime::JobWeldPlan p;
  p.name = w.name;
  p.joint = w.joint;
  p.planned_start_mm = placed.start_mm;
  p.planned_end_mm = placed.end_mm;
  p.scan_direction = placed.scan_direction;
  p.start_posture = placed.start_posture;
  p.torch = TorchAngles{w.travel_angle_rad, w.work_angle_rad, w.pitch_mm};
  if (w.posture_change && placed.posture_change_mm) {
    const job::PostureChange& c = *w.posture_change;
    p.posture_change = runtime::JobWeldPlan::PostureChange{
        *placed.posture_change_mm, TorchAngles{c.travel_angle_rad, c.work_angle_rad, c.pitch_mm}};
  }
  return p;
}

}  // namespace seamtrack::programs
