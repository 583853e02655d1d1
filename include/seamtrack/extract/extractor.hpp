#pragma once
// The per-frame extraction: stripe centre line -> joint features -> seam point, with ROI
// tracking across frames and a Kalman filter on the seam point (MULTI §3.1.1), and the
// pixel -> camera-frame point through the laser plane when a sensor model is given.
//
// Pure code: no threads, clocks or I/O; everything allocated at construction; process()
// does not allocate and never throws. Timing is the caller's business (it owns the clock).
#include "seamtrack/core/gray_view.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/extract/centerline.hpp"
#include "seamtrack/extract/features.hpp"

#include <optional>

namespace seamtrack::extract {

/// Constant-velocity Kalman filter on an image point (state u, v, du, dv per frame).
class PointKalman {
 public:
  PointKalman(double process_noise_px = 0.5, double measurement_noise_px = 0.3);
  void reset();
  bool initialised() const { return init_; }
  /// Advances one frame; returns the predicted point (the last state if not initialised).
  Vec2 predict();
  /// Fuses a measurement (after predict()).
  void update(const Vec2& z);
  Vec2 position() const { return Vec2(x_(0), x_(1)); }
  /// Gate distance: Mahalanobis-free, the prediction's 1-sigma position uncertainty in px.
  double position_sigma_px() const;

 private:
  double q_, r_;
  bool init_ = false;
  Eigen::Vector4d x_ = Eigen::Vector4d::Zero();
  Eigen::Matrix4d p_ = Eigen::Matrix4d::Identity();
};

struct ExtractorParams {
  CenterLineParams line;
  FeatureParams features;
  /// Tracking: a valid result's centre line becomes the next frame's prior; after this many
  /// invalid frames in a row the prior is dropped and the next frame starts cold.
  int lose_track_after = 3;
  /// While tracking, a seam point farther than this from the Kalman prediction is refused
  /// (an outlier, e.g. spatter on the groove) and the frame is not valid.
  double max_seam_jump_px = 12;
  double kalman_process_px = 0.5;
  double kalman_measurement_px = 0.3;
};

struct ExtractResult {
  bool valid = false;
  const char* reason = "";      // when not valid
  Vec2 seam_px = Vec2::Zero();  // the measured seam point (this frame's features)
  Vec2 filtered_px = Vec2::Zero();  // the Kalman-fused seam point
  Vec2 predicted_px = Vec2::Zero(); // the Kalman prediction before this frame
  bool tracked = false;         // the ROI came from the previous frame (else a cold search)
  bool has_3d = false;          // sensor model given and the triangulation worked
  Vec3 seam_cam_mm = Vec3::Zero();
  JointFeatures features;
  const CenterLine* line = nullptr;  // this frame's centre line (owned by the Extractor)
};

class Extractor {
 public:
  Extractor(Joint joint, int width, int height, const ExtractorParams& params = {},
            std::optional<SensorModel> sensor = std::nullopt);
  // The feature extractor keeps a pointer to sensor_: not copyable or movable.
  Extractor(const Extractor&) = delete;
  Extractor& operator=(const Extractor&) = delete;

  /// Processes the next frame of a sequence (uses the history), or an independent frame
  /// after reset().
  const ExtractResult& process(const GrayView& img);
  /// Forgets the history: the next frame starts cold.
  void reset();

  Joint joint() const { return features_.joint(); }
  const ExtractorParams& params() const { return p_; }

 private:
  ExtractorParams p_;
  std::optional<SensorModel> sensor_;
  CenterLineExtractor line_x_;
  FeatureExtractor features_;
  CenterLine line_, prior_;
  bool have_prior_ = false;
  int invalid_run_ = 0;
  PointKalman kf_;
  ExtractResult result_;
};

}  // namespace seamtrack::extract
