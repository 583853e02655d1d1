#include "seamtrack/extract/extractor.hpp"

#include <algorithm>
#include <cmath>

namespace seamtrack::extract {

PointKalman::PointKalman(double q, double r) : q_(q), r_(r) {}

void PointKalman::reset() {
  init_ = false;
  x_.setZero();
  p_.setIdentity();
}

Vec2 PointKalman::predict() {
  if (!init_) return position();
  Eigen::Matrix4d f = Eigen::Matrix4d::Identity();
  f(0, 2) = 1;
  f(1, 3) = 1;
  x_ = f * x_;
  // Process noise: white acceleration of q px/frame^2.
  Eigen::Matrix4d q = Eigen::Matrix4d::Zero();
  const double q2 = q_ * q_;
  q(0, 0) = q(1, 1) = q2 / 4;
  q(0, 2) = q(2, 0) = q(1, 3) = q(3, 1) = q2 / 2;
  q(2, 2) = q(3, 3) = q2;
  p_ = f * p_ * f.transpose() + q;
  return position();
}

void PointKalman::update(const Vec2& z) {
  if (!init_) {
    x_ << z.x(), z.y(), 0, 0;
    p_.setZero();
    p_(0, 0) = p_(1, 1) = r_ * r_;
    p_(2, 2) = p_(3, 3) = 4.0;  // unknown velocity: a few px per frame
    init_ = true;
    return;
  }
  Eigen::Matrix<double, 2, 4> h = Eigen::Matrix<double, 2, 4>::Zero();
  h(0, 0) = h(1, 1) = 1;
  const Eigen::Matrix2d s = h * p_ * h.transpose() + Eigen::Matrix2d::Identity() * (r_ * r_);
  const Eigen::Matrix<double, 4, 2> k = p_ * h.transpose() * s.inverse();
  x_ += k * (z - h * x_);
  p_ = (Eigen::Matrix4d::Identity() - k * h) * p_;
}

double PointKalman::position_sigma_px() const { return std::sqrt(std::max(p_(0, 0), p_(1, 1))); }

Extractor::Extractor(Joint joint, int width, int height, const ExtractorParams& p, std::optional<SensorModel> sensor)
    : p_(p),
      sensor_(std::move(sensor)),
      line_x_(width, height, p.line),
      features_(joint, width, p.features),
      kf_(p.kalman_process_px, p.kalman_measurement_px) {
  line_.allocate(width);
  prior_.allocate(width);
  // With the sensor model, the feature checks work in the laser plane (true angles and
  // distances) instead of through the image's anisotropy.
  if (sensor_) features_.set_sensor(&*sensor_);
}

void Extractor::reset() {
  have_prior_ = false;
  invalid_run_ = 0;
  kf_.reset();
}

const ExtractResult& Extractor::process(const GrayView& img) {
  ExtractResult& r = result_;
  r.valid = false;
  r.reason = "";
  r.has_3d = false;
  r.tracked = have_prior_;
  r.predicted_px = kf_.predict();
  r.line = &line_;

  line_x_.extract(img, have_prior_ ? &prior_ : nullptr, line_);
  // While tracking, the prediction is the features' prior: of candidates a frame scores alike,
  // the one on the track wins (the gate below still refuses an answer off it).
  if (kf_.initialised() && have_prior_) {
    features_.set_prior(r.predicted_px, p_.max_seam_jump_px + 3 * kf_.position_sigma_px());
  } else {
    features_.clear_prior();
  }
  features_.extract(line_, r.features);
  if (!r.features.valid) {
    r.reason = r.features.reason;
  } else if (kf_.initialised() && have_prior_ &&
             (r.features.seam_px - r.predicted_px).norm() > p_.max_seam_jump_px + 3 * kf_.position_sigma_px()) {
    r.reason = "seam point jumped away from its track";
  } else {
    r.valid = true;
    r.seam_px = r.features.seam_px;
  }

  if (r.valid) {
    kf_.update(r.seam_px);
    r.filtered_px = kf_.position();
    // The accepted line is the next frame's prior (same size: no allocation).
    std::copy(line_.v.begin(), line_.v.end(), prior_.v.begin());
    std::copy(line_.peak.begin(), line_.peak.end(), prior_.peak.begin());
    std::copy(line_.stripe_width.begin(), line_.stripe_width.end(), prior_.stripe_width.begin());
    std::copy(line_.state.begin(), line_.state.end(), prior_.state.begin());
    prior_.valid_count = line_.valid_count;
    prior_.u_min = line_.u_min;
    prior_.u_max = line_.u_max;
    prior_.roi_v0 = line_.roi_v0;
    prior_.roi_v1 = line_.roi_v1;
    prior_.from_prior = line_.from_prior;
    have_prior_ = true;
    invalid_run_ = 0;
    if (sensor_) {
      const Triangulated t = sensor_->pixel_to_camera(r.seam_px);
      r.has_3d = t.ok();
      if (t.ok()) r.seam_cam_mm = t.p;
    }
  } else {
    r.filtered_px = kf_.position();
    if (++invalid_run_ >= p_.lose_track_after) {
      have_prior_ = false;
      kf_.reset();
    }
  }
  return r;
}

}  // namespace seamtrack::extract
