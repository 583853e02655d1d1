#pragma once
// Simulated segmented scans for the reconstruction (issue 10): the sensor driven along straight
// segments over a simulated workpiece (sim::Workpiece); each profile is the true laser stripe
// projected into the camera through the sensor model, one point per camera column, with
// Gaussian pixel noise added to its row coordinate and triangulated back on the laser plane.
// Returns the scan and its truth (seam, lap top edge, start/end points, gap).
//
// The lap joint gets a gap under the upper sheet that varies along the seam
// (gap(s) = lap_gap_mm + lap_gap_wave_mm sin(2 pi s / L)), as RECON Fig. 12 measures: the sheet's
// top surface and edge face are raised by gap(s) along the section normal.
//
// Pure code (no I/O); deterministic for the seed.
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/recon/recon.hpp"
#include "seamtrack/recon/scan.hpp"
#include "seamtrack/sim/scenario.hpp"
#include "seamtrack/sim/workpiece.hpp"

#include <cstdint>
#include <string>

namespace seamtrack::recon {

struct ScanSimParams {
  double spacing_mm = 0.25;       // between profiles along the seam
  double segment_mm = 40;         // length of one straight segment along the seam
  double overrun_mm = 8;          // scan this far past both ends of the workpiece
  double noise_px = 0.3;          // std of the Gaussian noise on each column's stripe row
  double yaw_deg = 6;             // the sensor turned about the torch axis, alternating +/- per segment end
  double lap_gap_mm = 0.4;        // lap: mean gap under the upper sheet
  double lap_gap_wave_mm = 0.2;   // lap: amplitude of its variation along the seam
  double pose_noise_mm = 0;       // std per axis of the error of each recorded segment-end pose (the
  double pose_noise_deg = 0;      // robot's repeatability); the profiles come from the true poses
  std::uint64_t seed = 1;
  int width_px = 1536, height_px = 1024;
};

struct ScanSimResult {
  Scan scan;
  Truth truth;
  std::string error;  // empty on success
  bool ok() const { return error.empty(); }
};

/// The gap of the simulated lap at arc length s.
double sim_lap_gap(const ScanSimParams& p, double s_mm, double length_mm);

/// The scenario's workpiece (as the simulated cell builds it, with a 1 mm stripe step).
sim::WorkpieceResult workpiece_from_spec(const sim::WorkpieceSpec& spec);

ScanSimResult simulate_scan(const sim::Workpiece& wp, const SensorModel& sensor, const ScanSimParams& params);

}  // namespace seamtrack::recon
