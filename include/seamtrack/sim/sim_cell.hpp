#pragma once
// The simulated welding cell: a workpiece whose ground truth is known, a laser camera
// riding on the simulated robot's tool, and a simulated welder, all on one injected clock
// and one fault script. Chosen by `backend: sim` in the cell config; a real backend, not a
// test fixture.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/hal/camera.hpp"
#include "seamtrack/hal/clock.hpp"
#include "seamtrack/sim/renderer.hpp"
#include "seamtrack/sim/scenario.hpp"
#include "seamtrack/sim/sim_robot.hpp"
#include "seamtrack/sim/sim_welder.hpp"
#include "seamtrack/sim/workpiece.hpp"

#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

namespace seamtrack::sim {

class SimCamera;

class SimCell {
 public:
  /// Builds the cell; nullptr with `error` set when the scenario's workpiece cannot be built.
  static std::unique_ptr<SimCell> create(const config::CellConfig& cell, const Scenario& scenario,
                                         hal::Clock& clock, std::string& error);
  ~SimCell();
  SimCell(const SimCell&) = delete;
  SimCell& operator=(const SimCell&) = delete;

  hal::Camera& camera();
  SimRobot& robot() { return *robot_; }
  SimWelder& welder() { return *welder_; }
  const Workpiece& workpiece() const { return workpiece_; }
  /// Every workpiece: 0 is workpiece(), k the scenario's more_workpieces[k - 1].
  std::size_t workpiece_count() const { return 1 + others_.size(); }
  const Workpiece& workpiece(std::size_t k) const { return k == 0 ? workpiece_ : others_[k - 1]; }
  const Scenario& scenario() const { return scenario_; }
  const config::CellConfig& cell() const { return cell_; }
  const FaultSchedule& faults() const { return faults_; }
  hal::Clock& clock() { return clock_; }

  /// Where the torch starts: on the seam at robot.start_s_mm (by default before the seam's
  /// start, kStartMarginMm behind the pose whose laser line cuts the start), displaced by
  /// start_offset_mm.
  Transform start_pose() const;
  /// The torch on the true seam at arc length s (X along the seam, Z into the material).
  Transform tool_pose_on_seam(double s_mm) const { return workpiece_.tool_pose_on_seam(s_mm); }

  /// Renders the full sensor frame seen with the tool at base_T_tool. `out` must be the
  /// sensor size. `s_hint` is where to look for the laser plane's crossing of the seam.
  /// With several workpieces, the one whose seam is nearest the point where the laser plane
  /// cuts the tool's X axis is rendered (truth.workpiece); when that changes from the last
  /// frame, s_hint is replaced by that point's arc length on the new seam.
  void render_at(const Transform& base_T_tool, std::uint64_t frame_index, double s_hint_mm,
                 hal::Image8& out, FrameTruth& truth);

  /// Ground truth of a frame the camera delivered (by its sequence number); false when it
  /// is older than the last kTruthRing frames or was never delivered.
  bool truth_of(std::uint64_t sequence, FrameTruth& out) const;
  static constexpr std::size_t kTruthRing = 64;

 private:
  friend class SimCamera;
  SimCell(const config::CellConfig& cell, const Scenario& scenario, hal::Clock& clock, Workpiece wp,
          std::vector<Workpiece> others);
  void store_truth(const FrameTruth& t);

  config::CellConfig cell_;
  Scenario scenario_;
  hal::Clock& clock_;
  FaultSchedule faults_;
  Workpiece workpiece_;
  std::vector<Workpiece> others_;
  std::size_t last_workpiece_ = 0;  // rendered by the last render_at
  StripeRenderer renderer_;
  Stripe stripe_;  // scratch for render_at
  std::unique_ptr<SimRobot> robot_;
  std::unique_ptr<SimWelder> welder_;
  std::unique_ptr<SimCamera> camera_;
  mutable std::mutex truth_m_;
  std::vector<FrameTruth> truth_;  // ring, by sequence % kTruthRing
  std::vector<bool> truth_valid_;
};

/// The renderer's parameters for a scenario in a cell.
ImagingParams imaging_params(const config::CellConfig& cell, const Scenario& scenario);

}  // namespace seamtrack::sim
