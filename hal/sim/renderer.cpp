// StripeRenderer: laser-stripe images of the simulated workpiece, with effects and truth.
#include "seamtrack/sim/renderer.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <stdexcept>
#include <string>

namespace seamtrack::sim {

namespace {

constexpr int kNoiseN = 1 << 20;      // entries of the pixel-noise table (+ one row of slack)
constexpr int kSpeckleN = 1 << 14;    // entries of the along-stripe speckle table
constexpr int kMaxSamples = 1 << 16;  // projected samples per polyline batch
constexpr int kLutN = 8192;
constexpr float kLutQMax = 20.0f;     // exp(-q) tabulated for q in [0, 20)
constexpr int kProfileLutN = 1 << 16; // entries of the stripe-profile table (flat top, halo)
constexpr double kHaloWidth = 3.0;    // the halo's width relative to the core's
constexpr float kScale = 32.0f;       // signal units per gray level
constexpr double kScaleD = 32.0;
constexpr double kSampleStepPx = 0.45;
constexpr float kOverlapPx = 0.1f;    // strips of neighbouring segments overlap this much
constexpr float kCapCos = 0.99995f;   // turns sharper than ~0.01 rad get a round cap
constexpr std::uint32_t kStart = 1;   // sample starts a new run (not joined to the previous)
constexpr std::uint32_t kDrop = 2;

enum Stream : std::uint64_t {
  kStreamCorrupt = 1,
  kStreamRows,
  kStreamGrainRows,
  kStreamSpeckle,
  kStreamHoles,
  kStreamJump,
  kStreamSpatter,
  kStreamGlare,
  kStreamTear,
  kStreamSpeckleAlong,  // speckle_contrast (appended: the streams above keep their ids)
  kStreamWidth,         // stripe_width_variation
  kStreamGhost,         // ghost_line's brightness along it
};

constexpr std::uint64_t mix64(std::uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// Small counter-based generator: one independent stream per (seed, frame, stream id).
class Rng {
 public:
  Rng(std::uint64_t seed, std::uint64_t frame, std::uint64_t stream)
      : s_(mix64(mix64(seed ^ 0x5EEDF00Dull) ^ mix64(frame + 0x1234567ull) ^
                 mix64(stream * 0x632BE59BD9B4E019ull))) {}
  std::uint64_t next() {
    s_ += 0x9E3779B97F4A7C15ull;
    return mix64(s_);
  }
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  double uniform(double a, double b) { return a + (b - a) * uniform(); }
  double normal() {
    const double u1 = std::max(uniform(), 1e-300), u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }
  int below(int n) { return static_cast<int>(next() % static_cast<std::uint64_t>(n)); }

 private:
  std::uint64_t s_;
};

std::size_t row_offset(std::uint64_t seed, std::uint64_t frame, std::uint64_t stream, int y) {
  const std::uint64_t h =
      mix64(mix64(seed ^ (stream << 56)) ^ mix64(frame * std::uint64_t{0xD6E8FEB86659FD93} + static_cast<std::uint64_t>(y)));
  return static_cast<std::size_t>(h % static_cast<std::uint64_t>(kNoiseN));
}

double clamp_effect(double v) { return (std::isfinite(v) && v > 0) ? v : 0.0; }

// The along-stripe table (smoothed N(0, 1), kSpeckleN + 2 entries) at entry offset + arc *
// per_px, wrapping, linearly interpolated.
float along_stripe(const std::vector<float>& table, double offset, float arc, double per_px) {
  const double pos = std::fmod(offset + static_cast<double>(arc) * per_px, static_cast<double>(kSpeckleN));
  const auto k = static_cast<std::size_t>(pos);
  const auto fr = static_cast<float>(pos - static_cast<double>(k));
  return table[k] * (1 - fr) + table[k + 1] * fr;
}

// Is profile point q (on segment seg) seen from the camera at c (both in section (y, z))?
bool visible_from(const Vec2& c, const Vec2& q, int seg, std::span<const Vec2> prof) {
  const std::size_t n = prof.size();
  if (seg < 0 || static_cast<std::size_t>(seg) + 1 >= n) return false;
  const Vec2 d = prof[static_cast<std::size_t>(seg) + 1] - prof[static_cast<std::size_t>(seg)];
  const Vec2 outward(-d.y(), d.x());
  if ((c - q).dot(outward) <= 0.0) return false;  // back face (or edge-on)
  const Vec2 r = q - c;
  for (std::size_t j = 0; j + 1 < n; ++j) {
    if (static_cast<int>(j) == seg) continue;
    const Vec2 a = prof[j], e = prof[j + 1] - prof[j];
    const double denom = r.x() * e.y() - r.y() * e.x();
    if (std::abs(denom) < 1e-12) continue;
    const Vec2 ac = a - c;
    const double alpha = (ac.x() * e.y() - ac.y() * e.x()) / denom;
    const double beta = (ac.x() * r.y() - ac.y() * r.x()) / denom;
    if (beta < -1e-9 || beta > 1.0 + 1e-9) continue;
    if (alpha <= 1e-9 || alpha >= 1.0 - 1e-9) continue;
    if ((c + alpha * r - q).norm() < 1e-6) continue;  // touches q itself (shared vertex)
    return false;
  }
  return true;
}

}  // namespace

const char* to_string(CorruptKind k) {
  switch (k) {
    case CorruptKind::none: return "none";
    case CorruptKind::noise: return "noise";
    case CorruptKind::white: return "white";
    case CorruptKind::torn: return "torn";
  }
  return "?";
}

const char* to_string(StripeProfile p) {
  switch (p) {
    case StripeProfile::gaussian: return "gaussian";
    case StripeProfile::flat_top: return "flat_top";
  }
  return "?";
}

// ---------------------------------------------------------------------------------------
// Construction

StripeRenderer::StripeRenderer(const CameraModel& camera, int width_px, int height_px,
                               const ImagingParams& params)
    : cam_(camera), w_(width_px), h_(height_px) {
  if (w_ <= 0 || h_ <= 0 || w_ > 16384 || h_ > 16384) {
    throw std::invalid_argument("StripeRenderer: bad image size " + std::to_string(w_) + "x" +
                                std::to_string(h_));
  }
  const auto wz = static_cast<std::size_t>(w_), hz = static_cast<std::size_t>(h_);
  // Field of view: the largest undistorted radius of the image corners, with a margin.
  max_r2_ = 0;
  const Intrinsics& k = cam_.intrinsics();
  for (const Vec2& c : {Vec2(-0.5, -0.5), Vec2(w_ - 0.5, -0.5), Vec2(-0.5, h_ - 0.5),
                        Vec2(w_ - 0.5, h_ - 0.5)}) {
    const auto xy = cam_.pixel_to_normalized(c);
    const Vec2 fallback((c.x() - k.cx_px) / k.fx_px, (c.y() - k.cy_px) / k.fy_px);
    max_r2_ = std::max(max_r2_, (xy ? *xy : fallback).squaredNorm());
  }
  max_r2_ *= 1.3 * 1.3;

  // Fixed-seed tables: the per-frame randomness is in the offsets into them.
  Rng rng(0xC0FFEEull, 0, 0);
  unit_noise_.resize(static_cast<std::size_t>(kNoiseN) + wz);
  for (float& v : unit_noise_) v = static_cast<float>(std::clamp(rng.normal(), -5.0, 5.0));
  garbage_.resize(static_cast<std::size_t>(kNoiseN) + wz);
  for (std::uint8_t& b : garbage_) b = static_cast<std::uint8_t>(rng.next() >> 56);
  speckle_table_.resize(static_cast<std::size_t>(kSpeckleN) + 2);
  {
    std::vector<double> raw(static_cast<std::size_t>(kSpeckleN));
    for (double& v : raw) v = rng.normal();
    // Correlated over a few entries (1 entry = 1.5 px of stripe), renormalised to unit std.
    const double wts[5] = {0.1, 0.2, 0.4, 0.2, 0.1};
    const double norm = std::sqrt(0.01 + 0.04 + 0.16 + 0.04 + 0.01);
    for (int i = 0; i < kSpeckleN; ++i) {
      double acc = 0;
      for (int j = -2; j <= 2; ++j) {
        acc += wts[j + 2] * raw[static_cast<std::size_t>((i + j + kSpeckleN) % kSpeckleN)];
      }
      speckle_table_[static_cast<std::size_t>(i)] = static_cast<float>(acc / norm);
    }
    speckle_table_[kSpeckleN] = speckle_table_[0];
    speckle_table_[kSpeckleN + 1] = speckle_table_[1];
  }
  lut_.resize(kLutN + 1);
  for (int i = 0; i <= kLutN; ++i) {
    lut_[static_cast<std::size_t>(i)] =
        std::exp(-kLutQMax * static_cast<float>(i) / static_cast<float>(kLutN));
  }
  noise_.resize(unit_noise_.size());
  grain_.resize(unit_noise_.size());
  sig_.assign(wz * hz, 0);
  row_lo_.assign(hz, w_);
  row_hi_.assign(hz, -1);
  acc_.resize(wz);
  glare_col_a_.resize(wz);
  glare_col_b_.resize(wz);
  glare_row_a_.resize(hz);
  glare_row_b_.resize(hz);
  samples_.resize(kMaxSamples);
  profile_lut_.resize(static_cast<std::size_t>(kProfileLutN) + 1);
  use_stripe_profile(false);
  set_params(params);
}

void StripeRenderer::set_params(const ImagingParams& params) {
  p_ = params;
  p_.stripe_fwhm_px = (std::isfinite(p_.stripe_fwhm_px) && p_.stripe_fwhm_px > 0.5) ? p_.stripe_fwhm_px : 0.5;
  p_.peak_gray = std::clamp(clamp_effect(p_.peak_gray), 0.0, 2000.0);
  p_.background_gray = std::clamp(clamp_effect(p_.background_gray), 0.0, 255.0);
  p_.pixel_noise = std::min(clamp_effect(p_.pixel_noise), 100.0);
  p_.speckle = std::min(clamp_effect(p_.speckle), 5.0);
  p_.arc_glare = std::min(clamp_effect(p_.arc_glare), 1.0);
  p_.spatter = std::min(clamp_effect(p_.spatter), 1.0);
  p_.reflections = std::min(clamp_effect(p_.reflections), 1.0);
  p_.hole_probability = std::min(clamp_effect(p_.hole_probability), 1.0);
  p_.hole_length_px = clamp_effect(p_.hole_length_px);
  p_.jump_probability = std::min(clamp_effect(p_.jump_probability), 1.0);
  p_.jump_px = std::isfinite(p_.jump_px) ? p_.jump_px : 0.0;
  p_.jump_length_px = clamp_effect(p_.jump_length_px);
  p_.corrupt_frame_ratio = std::min(clamp_effect(p_.corrupt_frame_ratio), 1.0);
  p_.stripe_halo = std::min(clamp_effect(p_.stripe_halo), 0.5);
  p_.speckle_contrast = std::min(clamp_effect(p_.speckle_contrast), 2.0);
  p_.speckle_length_px = std::clamp(clamp_effect(p_.speckle_length_px), 0.5, 1000.0);
  p_.speckle_grain = std::min(clamp_effect(p_.speckle_grain), 1.0);
  p_.stripe_width_variation = std::min(clamp_effect(p_.stripe_width_variation), 1.0);
  p_.stripe_skew = std::isfinite(p_.stripe_skew) ? std::clamp(p_.stripe_skew, -0.5, 0.5) : 0.0;
  p_.ghost_line = std::min(clamp_effect(p_.ghost_line), 1.0);
  p_.ghost_offset_px = std::isfinite(p_.ghost_offset_px) ? std::clamp(p_.ghost_offset_px, -1000.0, 1000.0) : 0.0;
  p_.ghost_width_px = std::min(clamp_effect(p_.ghost_width_px), 100.0);
  rebuild_scaled_tables();
  rebuild_profile_table();
}

// The stripe's cross-section by q = d^2 / 2 sigma^2 (sigma = FWHM / 2.355): a Gaussian or
// super-Gaussian core, plus a halo share h of a Gaussian kHaloWidth times as wide, rescaled
// in q so that the profile is 1/2 at q = ln 2 (the FWHM stays stripe_fwhm_px).
void StripeRenderer::rebuild_profile_table() {
  custom_profile_ = p_.stripe_profile != StripeProfile::gaussian || p_.stripe_halo > 0;
  if (!custom_profile_) return;
  const double h = p_.stripe_halo;
  const double k2 = kHaloWidth * kHaloWidth;
  const bool flat = p_.stripe_profile == StripeProfile::flat_top;
  const double ln2 = std::log(2.0);
  auto f = [&](double q) {
    const double core = flat ? std::exp(-ln2 * (q / ln2) * (q / ln2)) : std::exp(-q);
    return (1 - h) * core + h * std::exp(-q / k2);
  };
  double lo = 0, hi = static_cast<double>(kLutQMax) * k2;  // f(lo) > 1/2 > f(hi)
  for (int i = 0; i < 100; ++i) {
    const double mid = 0.5 * (lo + hi);
    (f(mid) > 0.5 ? lo : hi) = mid;
  }
  const double scale = 0.5 * (lo + hi) / ln2;
  profile_qmax_ = h > 0 ? kLutQMax * static_cast<float>(k2) : kLutQMax;
  for (int i = 0; i <= kProfileLutN; ++i) {
    const double q = static_cast<double>(profile_qmax_) * i / kProfileLutN;
    profile_lut_[static_cast<std::size_t>(i)] = static_cast<float>(f(q * scale));
  }
}

void StripeRenderer::use_stripe_profile(bool on) {
  cur_fa_ = cur_fb_ = 1.0f;
  if (on && p_.stripe_skew != 0) {
    const double k = p_.stripe_skew;
    cur_fa_ = static_cast<float>(1.0 / ((1 - k) * (1 - k)));
    cur_fb_ = static_cast<float>(1.0 / ((1 + k) * (1 + k)));
  }
  if (on && custom_profile_) {
    cur_lut_ = profile_lut_.data();
    cur_qmax_ = profile_qmax_;
    cur_lut_n_ = kProfileLutN;
  } else {
    cur_lut_ = lut_.data();
    cur_qmax_ = kLutQMax;
    cur_lut_n_ = kLutN;
  }
  cur_lut_scale_ = static_cast<float>(cur_lut_n_) / cur_qmax_;
}

void StripeRenderer::rebuild_scaled_tables() {
  const float ns = static_cast<float>(p_.pixel_noise) * kScale;
  const float gs = (p_.speckle_grain > 0 ? static_cast<float>(std::hypot(0.5 * p_.speckle, p_.speckle_grain))
                                         : static_cast<float>(p_.speckle) * 0.5f) *
                   1024.0f;
  for (std::size_t i = 0; i < unit_noise_.size(); ++i) {
    noise_[i] = static_cast<std::int16_t>(std::clamp(std::lround(unit_noise_[i] * ns), -32000L, 32000L));
    grain_[i] = static_cast<std::int16_t>(std::clamp(std::lround(unit_noise_[i] * gs), -1000L, 20000L));
  }
}

// ---------------------------------------------------------------------------------------
// Truth

void StripeRenderer::project_truth(const Stripe& stripe, const Transform& base_T_camera,
                                   std::uint64_t frame_index, FrameTruth& truth) const {
  const Transform cam_T_base = base_T_camera.inverse();
  truth.frame_index = frame_index;
  truth.stripe_status = stripe.status;
  truth.seam_base_mm = stripe.seam_base_mm;
  truth.s_mm = stripe.seam_s_mm;
  truth.features_px.clear();
  truth.features_base_mm.clear();
  const auto seam = cam_.project(cam_T_base * stripe.seam_base_mm);
  truth.seam_projects = seam.has_value();
  truth.seam_px = seam.value_or(Vec2(-1, -1));
  truth.visible = stripe.ok() && seam && seam->x() >= -0.5 && seam->y() >= -0.5 &&
                  seam->x() < w_ - 0.5 && seam->y() < h_ - 0.5;
  for (const auto& f : stripe.features) {
    truth.features_base_mm.set(f.name, f.value);
    if (const auto px = cam_.project(cam_T_base * f.value)) truth.features_px.set(f.name, *px);
  }
}

// ---------------------------------------------------------------------------------------
// Sampling

bool StripeRenderer::project_sample(const Transform& camera_T_base, const Vec3& p_base,
                                    Vec2& uv) const {
  const Vec3 pc = camera_T_base * p_base;
  if (pc.z() <= 1e-6) return false;
  const Vec2 xy(pc.x() / pc.z(), pc.y() / pc.z());
  if (xy.squaredNorm() > max_r2_) return false;
  const auto px = cam_.normalized_to_pixel(xy);
  if (!px) return false;
  uv = *px;
  return true;
}

int StripeRenderer::build_stripe_samples(const Stripe& stripe, const Transform& camera_T_base,
                                         const Vec2& cam_section, FrameTruth& truth) {
  const auto pts = stripe.span();
  const auto prof = stripe.profile_span();
  const int cap = static_cast<int>(samples_.size());
  int n = 0;
  bool pending_break = true;
  float arc = 0;
  Vec2 last(0, 0);
  bool have_last = false;
  const auto amp = static_cast<float>(p_.peak_gray);
  auto sample = [&](const Vec3& x, const Vec2& yz, int seg) {
    Vec2 uv;
    if (n >= cap || !visible_from(cam_section, yz, seg, prof) ||
        !project_sample(camera_T_base, x, uv)) {
      pending_break = true;
      ++truth.stripe_samples_hidden;
      return;
    }
    if (have_last) arc += static_cast<float>((uv - last).norm());
    last = uv;
    have_last = true;
    samples_[static_cast<std::size_t>(n++)] =
        Sample{static_cast<float>(uv.x()), static_cast<float>(uv.y()), amp, arc,
               pending_break ? kStart : 0u, 1.0f};
    pending_break = false;
  };
  const int count = static_cast<int>(pts.size());
  for (int i = 0; i < count; ++i) {
    const StripePoint& a = pts[static_cast<std::size_t>(i)];
    if (a.run_start) pending_break = true;
    const bool has_next = i + 1 < count && !pts[static_cast<std::size_t>(i) + 1].run_start;
    if (!has_next) {
      // The last point of a run (a run of one point draws nothing).
      if (i > 0 && !a.run_start) {
        sample(a.p_base, a.yz, pts[static_cast<std::size_t>(i) - 1].segment);
      }
      pending_break = true;
      continue;
    }
    const StripePoint& b = pts[static_cast<std::size_t>(i) + 1];
    Vec2 ua, ub;
    double len_px = 50;
    if (project_sample(camera_T_base, a.p_base, ua) && project_sample(camera_T_base, b.p_base, ub)) {
      len_px = (ub - ua).norm();
    }
    const int m = std::clamp(static_cast<int>(std::ceil(len_px / kSampleStepPx)), 1, 8192);
    for (int j = 0; j < m; ++j) {
      const double lam = static_cast<double>(j) / static_cast<double>(m);
      sample(a.p_base + lam * (b.p_base - a.p_base), a.yz + lam * (b.yz - a.yz), a.segment);
    }
  }
  truth.stripe_samples_drawn = n;
  return n;
}

int StripeRenderer::build_ghost_samples(const Stripe& stripe, const MirrorPair& mp,
                                        const Transform& camera_T_base, const Vec2& cam_section) {
  const auto pts = stripe.span();
  const auto prof = stripe.profile_span();
  const int np = static_cast<int>(prof.size());
  if (mp.source < 0 || mp.mirror < 0 || mp.source + 1 >= np || mp.mirror + 1 >= np) return 0;
  const Vec2 ma = prof[static_cast<std::size_t>(mp.mirror)];
  const Vec2 mb = prof[static_cast<std::size_t>(mp.mirror) + 1];
  const Vec2 md = (mb - ma).normalized();
  const Vec2 mn(-md.y(), md.x());  // outward normal of the mirror surface
  if ((cam_section - ma).dot(mn) <= 0) return 0;
  const SectionFrame& f = stripe.frame;
  const Vec3 m0 = f.to_base(ma);
  const Vec3 n3 = (mn.x() * f.b + mn.y() * f.n).normalized();
  const int cap = static_cast<int>(samples_.size());
  // A faint, wider copy that fades away from the seam (the specular lobe is narrow).
  const double amp0 = p_.peak_gray * p_.reflections * 0.15;
  int n = 0;
  bool pending_break = true;
  auto sample = [&](const Vec3& x, const Vec2& yz) {
    const Vec2 yzm = yz - 2.0 * (yz - ma).dot(mn) * mn;  // virtual point in the section
    // Seen only through the mirror: the ray to the virtual point crosses the mirror segment.
    const Vec2 r = yzm - cam_section, e = mb - ma, ac = ma - cam_section;
    const double denom = r.x() * e.y() - r.y() * e.x();
    bool through = false;
    if (std::abs(denom) > 1e-12) {
      const double alpha = (ac.x() * e.y() - ac.y() * e.x()) / denom;
      const double beta = (ac.x() * r.y() - ac.y() * r.x()) / denom;
      through = alpha > 0 && alpha < 1 && beta >= 0 && beta <= 1;
    }
    Vec2 uv;
    const Vec3 xm = x - 2.0 * (x - m0).dot(n3) * n3;
    if (n >= cap || !through || !project_sample(camera_T_base, xm, uv)) {
      pending_break = true;
      return;
    }
    const auto amp = static_cast<float>(amp0 * std::exp(-yz.norm() / 15.0));
    samples_[static_cast<std::size_t>(n++)] = Sample{static_cast<float>(uv.x()),
                                                     static_cast<float>(uv.y()), amp, 0.0f,
                                                     pending_break ? kStart : 0u, 1.0f};
    pending_break = false;
  };
  const int count = static_cast<int>(pts.size());
  for (int i = 0; i + 1 < count; ++i) {
    const StripePoint& a = pts[static_cast<std::size_t>(i)];
    const StripePoint& b = pts[static_cast<std::size_t>(i) + 1];
    if (b.run_start || a.segment != mp.source) {
      pending_break = true;
      continue;
    }
    Vec2 ua, ub;
    double len_px = 50;
    if (project_sample(camera_T_base, a.p_base, ua) && project_sample(camera_T_base, b.p_base, ub)) {
      len_px = (ub - ua).norm();
    }
    const int m = std::clamp(static_cast<int>(std::ceil(len_px / kSampleStepPx)), 1, 8192);
    for (int j = 0; j <= m; ++j) {
      const double lam = static_cast<double>(j) / static_cast<double>(m);
      sample(a.p_base + lam * (b.p_base - a.p_base), a.yz + lam * (b.yz - a.yz));
    }
  }
  return n;
}

// ---------------------------------------------------------------------------------------
// Rasterisation into sig_ (max of Gaussian profiles)

void StripeRenderer::raster_disk(float u, float v, float amp, float inv2s2, float radius) {
  const float r2 = radius * radius;
  const int y0 = std::max(0, static_cast<int>(std::ceil(v - radius)));
  const int y1 = std::min(h_ - 1, static_cast<int>(std::floor(v + radius)));
  const float lut_scale = cur_lut_scale_;
  const float* lut = cur_lut_;
  const float q_max = cur_qmax_;
  const float a32 = amp * kScale;
  const float i2a = inv2s2 * cur_fa_, i2b = inv2s2 * cur_fb_;
  for (int y = y0; y <= y1; ++y) {
    const float dy = static_cast<float>(y) - v;
    const float i2 = dy >= 0 ? i2b : i2a;
    const float half = std::sqrt(std::max(0.0f, r2 - dy * dy));
    const int x0 = std::max(0, static_cast<int>(std::ceil(u - half)));
    const int x1 = std::min(w_ - 1, static_cast<int>(std::floor(u + half)));
    if (x0 > x1) continue;
    std::uint16_t* row = sig_.data() + static_cast<std::size_t>(y) * static_cast<std::size_t>(w_);
    for (int x = x0; x <= x1; ++x) {
      const float dx = static_cast<float>(x) - u;
      const float q = (dx * dx + dy * dy) * i2;
      if (q >= q_max) continue;
      const float val = a32 * lut[static_cast<std::size_t>(q * lut_scale)];
      const auto iv = static_cast<std::uint16_t>(std::min(val, 65535.0f));
      row[x] = std::max(row[x], iv);
    }
    row_lo_[static_cast<std::size_t>(y)] = std::min(row_lo_[static_cast<std::size_t>(y)], x0);
    row_hi_[static_cast<std::size_t>(y)] = std::max(row_hi_[static_cast<std::size_t>(y)], x1);
  }
}

void StripeRenderer::raster_segment(const Sample& a, const Sample& b, float inv2s2, float radius) {
  const float dx = b.u - a.u, dy = b.v - a.v;
  const float len = std::sqrt(dx * dx + dy * dy);
  if (len < 1e-6f) return;
  const float tx = dx / len, ty = dy / len;
  const float nx = -ty, ny = tx;
  const float lam0 = -kOverlapPx, lam1 = len + kOverlapPx;
  const float lut_scale = cur_lut_scale_;
  const float* lut = cur_lut_;
  const float q_max = cur_qmax_;
  const float i2a = inv2s2 * cur_fa_, i2b = inv2s2 * cur_fb_;  // toward -v, +v
  // Amplitude linear along the segment: a32 at a, plus da32 per px of foot position.
  const float a32 = a.amp * kScale;
  const float da32 = (b.amp - a.amp) * kScale / len;
  if (std::abs(tx) >= std::abs(ty)) {
    // Mostly horizontal: the strip across it is mostly vertical; walk its rows.
    const float ext_y = std::abs(ny) * radius + std::max(std::abs(ty * lam0), std::abs(ty * lam1));
    const int y0 = std::max(0, static_cast<int>(std::ceil(std::min(a.v, b.v) - ext_y)));
    const int y1 = std::min(h_ - 1, static_cast<int>(std::floor(std::max(a.v, b.v) + ext_y)));
    const float inv_tx = 1.0f / tx;
    for (int y = y0; y <= y1; ++y) {
      const float py = static_cast<float>(y) - a.v;
      const float base = a.u - ty * py * inv_tx;
      float u0 = base + lam0 * inv_tx, u1 = base + lam1 * inv_tx;
      if (u0 > u1) std::swap(u0, u1);
      const int x0 = std::max(0, static_cast<int>(std::ceil(u0)));
      const int x1 = std::min(w_ - 1, static_cast<int>(std::floor(u1)));
      if (x0 > x1) continue;
      std::uint16_t* row = sig_.data() + static_cast<std::size_t>(y) * static_cast<std::size_t>(w_);
      bool any = false;
      for (int x = x0; x <= x1; ++x) {
        const float px = static_cast<float>(x) - a.u;
        const float mu = px * nx + py * ny;
        const float q = mu * mu * (mu * ny >= 0 ? i2b : i2a);
        if (q >= q_max) continue;
        const float lam = std::clamp(px * tx + py * ty, 0.0f, len);
        const float val = (a32 + da32 * lam) * lut[static_cast<std::size_t>(q * lut_scale)];
        const auto iv = static_cast<std::uint16_t>(std::min(val, 65535.0f));
        row[x] = std::max(row[x], iv);
        any = true;
      }
      if (any) {
        row_lo_[static_cast<std::size_t>(y)] = std::min(row_lo_[static_cast<std::size_t>(y)], x0);
        row_hi_[static_cast<std::size_t>(y)] = std::max(row_hi_[static_cast<std::size_t>(y)], x1);
      }
    }
  } else {
    // Mostly vertical: walk the columns of the (mostly horizontal) strip.
    const float ext_x = std::abs(nx) * radius + std::max(std::abs(tx * lam0), std::abs(tx * lam1));
    const int x0 = std::max(0, static_cast<int>(std::ceil(std::min(a.u, b.u) - ext_x)));
    const int x1 = std::min(w_ - 1, static_cast<int>(std::floor(std::max(a.u, b.u) + ext_x)));
    const float inv_ty = 1.0f / ty;
    for (int x = x0; x <= x1; ++x) {
      const float px = static_cast<float>(x) - a.u;
      const float base = a.v - tx * px * inv_ty;
      float v0 = base + lam0 * inv_ty, v1 = base + lam1 * inv_ty;
      if (v0 > v1) std::swap(v0, v1);
      const int y0 = std::max(0, static_cast<int>(std::ceil(v0)));
      const int y1 = std::min(h_ - 1, static_cast<int>(std::floor(v1)));
      for (int y = y0; y <= y1; ++y) {
        const float py = static_cast<float>(y) - a.v;
        const float mu = px * nx + py * ny;
        const float q = mu * mu * (mu * ny >= 0 ? i2b : i2a);
        if (q >= q_max) continue;
        const float lam = std::clamp(px * tx + py * ty, 0.0f, len);
        const float val = (a32 + da32 * lam) * lut[static_cast<std::size_t>(q * lut_scale)];
        const auto iv = static_cast<std::uint16_t>(std::min(val, 65535.0f));
        std::uint16_t& px_ref = sig_[static_cast<std::size_t>(y) * static_cast<std::size_t>(w_) +
                                     static_cast<std::size_t>(x)];
        px_ref = std::max(px_ref, iv);
        row_lo_[static_cast<std::size_t>(y)] = std::min(row_lo_[static_cast<std::size_t>(y)], x);
        row_hi_[static_cast<std::size_t>(y)] = std::max(row_hi_[static_cast<std::size_t>(y)], x);
      }
    }
  }
}

void StripeRenderer::raster_polyline(const Sample* s, int n, float sigma) {
  if (n <= 0) return;
  float amp_max = 0;
  for (int i = 0; i < n; ++i) amp_max = std::max(amp_max, s[i].amp);
  if (amp_max <= 0) return;
  const float inv2s2 = 1.0f / (2.0f * sigma * sigma);
  // Cut off where the profile falls below 1/4 gray.
  float qmax = std::min(kLutQMax - 0.01f, std::log(std::max(4.0f * amp_max, 1.5f)));
  if (cur_lut_ != lut_.data()) {  // the stripe's own profile: where its (decreasing) table does
    int lo = 0, hi = cur_lut_n_;
    while (lo < hi) {
      const int mid = (lo + hi) / 2;
      if (amp_max * cur_lut_[static_cast<std::size_t>(mid)] < 0.25f) hi = mid; else lo = mid + 1;
    }
    qmax = std::min(cur_qmax_ * (1.0f - 1e-4f), static_cast<float>(lo + 1) / cur_lut_scale_);
  }
  const float wide = std::min(cur_fa_, cur_fb_);  // the wider side (stripe_skew) sets the reach
  const float radius = std::sqrt(qmax / (inv2s2 * wide));
  // The width at sample i (stripe_width_variation; wf = 1 is the polyline's sigma exactly).
  auto geometry = [&](int i, float& i2, float& rad) {
    if (s[i].wf == 1.0f) {
      i2 = inv2s2;
      rad = radius;
      return;
    }
    const float sg = sigma * s[i].wf;
    i2 = 1.0f / (2.0f * sg * sg);
    rad = std::sqrt(qmax / (i2 * wide));
  };
  auto starts = [&](int i) { return i == 0 || (s[i].flags & kStart) != 0; };
  auto ends = [&](int i) { return i + 1 >= n || (s[i + 1].flags & kStart) != 0; };
  // A round cap where a run starts or ends, or the polyline turns by more than ~0.01 rad
  // (the strips of the two segments leave a wedge uncovered there).
  auto needs_cap = [&](int i) {
    if (starts(i) || ends(i)) return true;
    const float ax = s[i].u - s[i - 1].u, ay = s[i].v - s[i - 1].v;
    const float bx = s[i + 1].u - s[i].u, by = s[i + 1].v - s[i].v;
    const float la = ax * ax + ay * ay, lb = bx * bx + by * by;
    return la < 1e-12f || lb < 1e-12f || (ax * bx + ay * by) < kCapCos * std::sqrt(la * lb);
  };
  constexpr int kMaxMerge = 8;       // samples per drawn chord at most
  constexpr float kMergeTolPx = 0.01f;  // intermediate samples this close to the chord
  int i = 0;
  while (i < n) {
    float i2 = inv2s2, rad = radius;
    geometry(i, i2, rad);
    if (needs_cap(i) && s[i].amp > 0) raster_disk(s[i].u, s[i].v, s[i].amp, i2, rad);
    if (ends(i)) {
      ++i;
      continue;
    }
    // Longest chord i -> j over straight, evenly bright samples (fewer, longer strips).
    int j = i + 1;
    for (int k = i + 2; k <= std::min(n - 1, i + kMaxMerge); ++k) {
      if (starts(k) || needs_cap(k - 1)) break;
      const float dx = s[k].u - s[i].u, dy = s[k].v - s[i].v;
      const float len = std::sqrt(dx * dx + dy * dy);
      if (len < 1e-6f) break;
      bool ok = true;
      for (int m = i + 1; m < k && ok; ++m) {
        const float dev = std::abs((s[m].u - s[i].u) * dy - (s[m].v - s[i].v) * dx) / len;
        const float f = static_cast<float>(m - i) / static_cast<float>(k - i);
        const float lin = s[i].amp + f * (s[k].amp - s[i].amp);
        ok = dev < kMergeTolPx && std::abs(s[m].amp - lin) <= 0.02f * lin &&
             std::abs(s[m].wf - s[i].wf) <= 0.01f * s[i].wf;
      }
      if (!ok) break;
      j = k;
    }
    raster_segment(s[i], s[j], i2, rad);
    // Interior samples skipped by the chord never need caps (checked above).
    i = j;
  }
}

// ---------------------------------------------------------------------------------------
// Spatter

void StripeRenderer::draw_spatter(const Vec2& gc, FrameTruth& truth) {
  Rng rng(p_.seed, truth.frame_index, kStreamSpatter);
  const double sp = p_.spatter;
  const int blobs = static_cast<int>(std::lround(sp * 40.0 * rng.uniform(0.6, 1.4)));
  const int streaks = static_cast<int>(std::lround(sp * 12.0 * rng.uniform(0.5, 1.5)));
  const double peak = std::max(p_.peak_gray, 100.0);
  auto position = [&]() {
    Vec2 c;
    if (rng.uniform() < 0.65) {  // thrown from the arc: around the torch side
      c = gc + 0.35 * h_ * Vec2(rng.normal(), rng.normal());
      if (c.x() >= 0 && c.y() >= 0 && c.x() <= w_ - 1 && c.y() <= h_ - 1) return c;
    }
    return Vec2(rng.uniform(0, w_ - 1), rng.uniform(0, h_ - 1));
  };
  for (int i = 0; i < blobs + streaks && truth.spatter_count < kMaxSpatter; ++i) {
    SpatterMark m;
    m.streak = i >= blobs;
    m.from_px = position();
    // Log-uniform brightness 0.3x .. 4x the stripe's peak: about half are brighter.
    m.peak_gray = peak * std::exp(rng.uniform(std::log(0.3), std::log(4.0)));
    if (!m.streak) {
      m.radius_px = rng.uniform(1.5, 5.0);
      m.to_px = m.from_px;
      const float sigma = static_cast<float>(m.radius_px / 2.0);
      const float inv2s2 = 1.0f / (2.0f * sigma * sigma);
      const float qmax = std::min(kLutQMax - 0.01f, std::log(4.0f * static_cast<float>(m.peak_gray)));
      raster_disk(static_cast<float>(m.from_px.x()), static_cast<float>(m.from_px.y()),
                  static_cast<float>(m.peak_gray), inv2s2, std::sqrt(qmax / inv2s2));
      ++truth.effects.spatter_blobs;
    } else {
      const double ang = rng.uniform(0, 2 * std::numbers::pi);
      const double len = rng.uniform(8, 40);
      m.to_px = m.from_px + len * Vec2(std::cos(ang), std::sin(ang));
      m.radius_px = rng.uniform(0.7, 1.3);
      Sample s2[2] = {{static_cast<float>(m.from_px.x()), static_cast<float>(m.from_px.y()),
                       static_cast<float>(m.peak_gray), 0.0f, kStart, 1.0f},
                      {static_cast<float>(m.to_px.x()), static_cast<float>(m.to_px.y()),
                       static_cast<float>(m.peak_gray), 0.0f, 0u, 1.0f}};
      raster_polyline(s2, 2, static_cast<float>(m.radius_px));
      ++truth.effects.spatter_streaks;
    }
    truth.spatter[static_cast<std::size_t>(truth.spatter_count++)] = m;
  }
}

// ---------------------------------------------------------------------------------------
// Composition: background + noise + glare + signal, clipped to 8 bits; clears sig_.

void StripeRenderer::set_row_window(int first_row, int rows) noexcept {
  if (rows <= 0) {
    win_lo_ = 0;
    win_hi_ = h_;
    return;
  }
  win_lo_ = std::clamp(first_row, 0, h_);
  win_hi_ = std::clamp(first_row + rows, win_lo_, h_);
}

void StripeRenderer::set_light_gain(double gain) noexcept {
  gain_ = std::isfinite(gain) ? std::clamp(gain, 1.0 / 64.0, 16.0) : 1.0;
  gain_q10_ = static_cast<std::int32_t>(std::lround(gain_ * 1024.0));
}

void StripeRenderer::compose(std::uint64_t frame_index, hal::Image8& out, bool glare) {
  const bool unit = gain_q10_ == 1024;
  const float gf = static_cast<float>(gain_);
  const auto bg = static_cast<std::int32_t>(std::lround(p_.background_gray * gain_ * kScaleD));
  const auto bg8 = static_cast<std::uint8_t>(std::clamp((bg + 16) >> 5, 0, 255));
  const bool noise = p_.pixel_noise > 0;
  const bool grain = p_.speckle > 0 || p_.speckle_grain > 0;
  const std::size_t wz = static_cast<std::size_t>(w_);
  std::int32_t* acc = acc_.data();
  // Background and noise only, in 16-bit lanes (|bg + noise| < 2^15 by construction).
  auto plain = [&](const std::int16_t* nz, std::uint8_t* o, std::size_t a, std::size_t b) {
    if (nz == nullptr) {
      std::memset(o + a, bg8, b - a);
      return;
    }
    const auto bg16 = static_cast<std::int16_t>(bg + 16);
    for (std::size_t x = a; x < b; ++x) {
      std::int16_t v = static_cast<std::int16_t>((bg16 + nz[x]) >> 5);
      v = v < 0 ? std::int16_t{0} : v;
      v = v > 255 ? std::int16_t{255} : v;
      o[x] = static_cast<std::uint8_t>(v);
    }
  };
  auto to8 = [&](std::uint8_t* o, std::size_t a, std::size_t b) {
    for (std::size_t x = a; x < b; ++x) {
      std::int32_t v = (acc[x] + 16) >> 5;
      v = v < 0 ? 0 : v;
      v = v > 255 ? 255 : v;
      o[x] = static_cast<std::uint8_t>(v);
    }
  };
  // Background, noise and glare outside the signal's span, in one pass.
  auto glared = [&](const std::int16_t* nz, std::uint8_t* o, std::size_t a, std::size_t b,
                    float ra, float rb) {
    const float* ca = glare_col_a_.data();
    const float* cb = glare_col_b_.data();
    const std::int32_t bgr = bg + 16;
    if (nz == nullptr) {
      for (std::size_t x = a; x < b; ++x) {
        std::int32_t v = (bgr + static_cast<std::int32_t>(ra * ca[x] + rb * cb[x])) >> 5;
        v = v > 255 ? 255 : v;
        o[x] = static_cast<std::uint8_t>(v);
      }
      return;
    }
    for (std::size_t x = a; x < b; ++x) {
      std::int32_t v = (bgr + nz[x] + static_cast<std::int32_t>(ra * ca[x] + rb * cb[x])) >> 5;
      v = v < 0 ? 0 : v;
      v = v > 255 ? 255 : v;
      o[x] = static_cast<std::uint8_t>(v);
    }
  };
  for (int y = 0; y < h_; ++y) {
    const auto yz = static_cast<std::size_t>(y);
    const int lo = row_lo_[yz], hi = row_hi_[yz];
    const bool span = lo <= hi;
    if (y < win_lo_ || y >= win_hi_) {  // outside the row window: not composed, only cleared
      if (span) {
        std::memset(sig_.data() + yz * wz + static_cast<std::size_t>(lo), 0, static_cast<std::size_t>(hi - lo + 1) * sizeof(std::uint16_t));
        row_lo_[yz] = w_;
        row_hi_[yz] = -1;
      }
      continue;
    }
    const std::int16_t* nz =
        noise ? noise_.data() + row_offset(p_.seed, frame_index, kStreamRows, y) : nullptr;
    std::uint8_t* o = out.row(y);
    // The part of the row the signal lives in.
    const std::size_t a = span ? static_cast<std::size_t>(lo) : wz;
    const std::size_t b = span ? static_cast<std::size_t>(hi) + 1 : wz;
    if (glare) {
      const float ga = unit ? glare_row_a_[yz] : glare_row_a_[yz] * gf;
      const float gb = unit ? glare_row_b_[yz] : glare_row_b_[yz] * gf;
      glared(nz, o, 0, a, ga, gb);
      glared(nz, o, b, wz, ga, gb);
    } else {
      plain(nz, o, 0, a);
      plain(nz, o, b, wz);
    }
    if (a >= b) continue;
    if (nz != nullptr) {
      for (std::size_t x = a; x < b; ++x) acc[x] = bg + nz[x];
    } else {
      std::fill(acc + a, acc + b, bg);
    }
    if (glare) {
      const float ra = unit ? glare_row_a_[yz] : glare_row_a_[yz] * gf;
      const float rb = unit ? glare_row_b_[yz] : glare_row_b_[yz] * gf;
      const float* ca = glare_col_a_.data();
      const float* cb = glare_col_b_.data();
      for (std::size_t x = a; x < b; ++x) acc[x] += static_cast<std::int32_t>(ra * ca[x] + rb * cb[x]);
    }
    if (span) {
      std::uint16_t* sg = sig_.data() + yz * wz;
      const auto l = static_cast<std::size_t>(lo), hh = static_cast<std::size_t>(hi) + 1;
      if (grain) {
        const std::int16_t* gr = grain_.data() + row_offset(p_.seed, frame_index, kStreamGrainRows, y);
        if (unit) {
          for (std::size_t x = l; x < hh; ++x) {
            acc[x] += (static_cast<std::int32_t>(sg[x]) * (1024 + gr[x])) >> 10;
          }
        } else {
          for (std::size_t x = l; x < hh; ++x) {
            const std::int32_t lit = (static_cast<std::int32_t>(sg[x]) * (1024 + gr[x])) >> 10;
            acc[x] += static_cast<std::int32_t>((static_cast<std::int64_t>(lit) * gain_q10_) >> 10);
          }
        }
      } else if (unit) {
        for (std::size_t x = l; x < hh; ++x) acc[x] += sg[x];
      } else {
        for (std::size_t x = l; x < hh; ++x) acc[x] += (static_cast<std::int32_t>(sg[x]) * gain_q10_) >> 10;
      }
      std::memset(sg + l, 0, (hh - l) * sizeof(std::uint16_t));
      row_lo_[yz] = w_;
      row_hi_[yz] = -1;
    }
    to8(o, a, b);
  }
}

void StripeRenderer::corrupt_frame(CorruptKind kind, std::uint64_t frame_index, hal::Image8& out) {
  const std::size_t wz = static_cast<std::size_t>(w_);
  switch (kind) {
    case CorruptKind::none:
      return;
    case CorruptKind::noise:
      for (int y = 0; y < h_; ++y) {
        std::memcpy(out.row(y), garbage_.data() + row_offset(p_.seed, frame_index, kStreamTear, y), wz);
      }
      return;
    case CorruptKind::white:
      for (int y = 0; y < h_; ++y) std::memset(out.row(y), 255, wz);
      return;
    case CorruptKind::torn: {
      // A torn transfer: a band of garbage rows, the rest of the frame shifted sideways.
      Rng rng(p_.seed, frame_index, kStreamTear);
      const int y0 = static_cast<int>(rng.uniform(0.15, 0.85) * h_);
      const int band = 4 + rng.below(21);
      int dx = static_cast<int>(rng.uniform(0.05, 0.35) * w_);
      if (rng.uniform() < 0.5) dx = w_ - dx;
      for (int y = y0; y < h_; ++y) {
        std::uint8_t* r = out.row(y);
        if (y < y0 + band) {
          std::memcpy(r, garbage_.data() + row_offset(p_.seed, frame_index, kStreamTear, y), wz);
        } else {
          std::rotate(r, r + dx, r + w_);
        }
      }
      return;
    }
  }
}

// ---------------------------------------------------------------------------------------
// The frame

void StripeRenderer::render(const Stripe& stripe, const Transform& base_T_camera,
                            std::uint64_t frame_index, hal::Image8& out, FrameTruth& truth,
                            const std::optional<Vec3>& torch_tip_base_mm) {
  if (out.width != w_ || out.height != h_ || out.empty() || out.stride < w_) {
    throw std::invalid_argument("StripeRenderer::render: image is " + std::to_string(out.width) +
                                "x" + std::to_string(out.height) + ", expected " +
                                std::to_string(w_) + "x" + std::to_string(h_));
  }
  truth.effects = AppliedEffects{};
  truth.corrupt = false;
  truth.corrupt_kind = CorruptKind::none;
  truth.stripe_samples_drawn = 0;
  truth.stripe_samples_hidden = 0;
  truth.spatter_count = 0;
  truth.jump_shift_px = 0;
  truth.jump = StripeStretch{};
  project_truth(stripe, base_T_camera, frame_index, truth);

  // Corrupt frame?
  {
    Rng rng(p_.seed, frame_index, kStreamCorrupt);
    const double u = rng.uniform();
    const double kind = rng.uniform();
    if (u < p_.corrupt_frame_ratio) {
      truth.corrupt = true;
      truth.corrupt_kind = kind < 0.4 ? CorruptKind::noise
                           : kind < 0.6 ? CorruptKind::white
                                        : CorruptKind::torn;
      if (truth.corrupt_kind != CorruptKind::torn) {
        corrupt_frame(truth.corrupt_kind, frame_index, out);
        return;
      }
    }
  }

  const Transform cam_T_base = base_T_camera.inverse();
  const Vec2 cam_section = stripe.frame.to_section(base_T_camera.translation());
  const float sigma = static_cast<float>(p_.stripe_fwhm_px / (2.0 * std::sqrt(2.0 * std::log(2.0))));

  // The stripe.
  int n = build_stripe_samples(stripe, cam_T_base, cam_section, truth);
  if (n > 0) {
    const float total_arc = samples_[static_cast<std::size_t>(n - 1)].arc;
    if (p_.speckle > 0) {
      truth.effects.speckle = true;
      Rng rng(p_.seed, frame_index, kStreamSpeckle);
      const double off = rng.uniform(0, kSpeckleN);
      const auto sp = static_cast<float>(p_.speckle);
      for (int i = 0; i < n; ++i) {
        Sample& s = samples_[static_cast<std::size_t>(i)];
        const double pos = std::fmod(off + static_cast<double>(s.arc) / 1.5, static_cast<double>(kSpeckleN));
        const auto k = static_cast<std::size_t>(pos);
        const auto fr = static_cast<float>(pos - static_cast<double>(k));
        const float g = speckle_table_[k] * (1 - fr) + speckle_table_[k + 1] * fr;
        s.amp *= std::exp(sp * g - 0.5f * sp * sp);  // log-normal, mean 1
      }
    }
    if (p_.speckle_contrast > 0) {
      // Log-normal along the stripe with std/mean = speckle_contrast; the table's correlation
      // falls to 1/e over about 2.3 entries, so 2.3 entries per speckle_length_px.
      truth.effects.speckle = true;
      Rng rng(p_.seed, frame_index, kStreamSpeckleAlong);
      const double off = rng.uniform(0, kSpeckleN);
      const double per_px = 2.3 / p_.speckle_length_px;
      const auto sp = static_cast<float>(std::sqrt(std::log1p(p_.speckle_contrast * p_.speckle_contrast)));
      for (int i = 0; i < n; ++i) {
        Sample& s = samples_[static_cast<std::size_t>(i)];
        s.amp *= std::exp(sp * along_stripe(speckle_table_, off, s.arc, per_px) - 0.5f * sp * sp);
      }
    }
    if (p_.stripe_width_variation > 0) {
      // Log-normal width factor along the stripe, correlated over about kWidthLengthPx.
      Rng rng(p_.seed, frame_index, kStreamWidth);
      const double off = rng.uniform(0, kSpeckleN);
      const double per_px = 2.3 / kWidthLengthPx;
      const auto sw = static_cast<float>(p_.stripe_width_variation);
      for (int i = 0; i < n; ++i) {
        Sample& s = samples_[static_cast<std::size_t>(i)];
        s.wf = std::clamp(std::exp(sw * along_stripe(speckle_table_, off, s.arc, per_px)), 0.25f, 4.0f);
      }
    }
    bool dropped = false;
    if (p_.hole_probability > 0) {
      Rng rng(p_.seed, frame_index, kStreamHoles);
      if (rng.uniform() < p_.hole_probability) {
        const int holes = rng.uniform() < 0.7 ? 1 : 2;
        for (int hI = 0; hI < holes; ++hI) {
          const float len = static_cast<float>(p_.hole_length_px * rng.uniform(0.5, 1.5));
          const float c = static_cast<float>(rng.uniform(0, total_arc));
          const float a0 = c - len / 2, a1 = c + len / 2;
          int first = -1, last = -1;
          for (int i = 0; i < n; ++i) {
            Sample& s = samples_[static_cast<std::size_t>(i)];
            if (s.arc >= a0 && s.arc <= a1) {
              s.flags |= kDrop;
              if (first < 0) first = i;
              last = i;
            }
          }
          if (first >= 0) {
            const Sample& f = samples_[static_cast<std::size_t>(first)];
            const Sample& l = samples_[static_cast<std::size_t>(last)];
            truth.holes[static_cast<std::size_t>(truth.effects.holes++)] =
                StripeStretch{Vec2(f.u, f.v), Vec2(l.u, l.v)};
            dropped = true;
          }
        }
      }
    }
    if (p_.jump_probability > 0 && p_.jump_px != 0) {
      Rng rng(p_.seed, frame_index, kStreamJump);
      if (rng.uniform() < p_.jump_probability) {
        const float len = static_cast<float>(p_.jump_length_px);
        const float a0 = static_cast<float>(rng.uniform(0, std::max(0.0f, total_arc - len)));
        const float a1 = a0 + len;
        const double shift = p_.jump_px * rng.uniform(0.7, 1.3) * (rng.uniform() < 0.5 ? -1 : 1);
        int first = -1, last = -1;
        for (int i = 0; i < n; ++i) {
          Sample& s = samples_[static_cast<std::size_t>(i)];
          const bool in = s.arc >= a0 && s.arc <= a1;
          if (in) {
            if (first < 0) {
              first = i;
              s.flags |= kStart;
            }
            last = i;
            s.v += static_cast<float>(shift);
          } else if (first >= 0 && last == i - 1) {
            s.flags |= kStart;
          }
        }
        if (first >= 0) {
          truth.effects.jump = true;
          truth.jump_shift_px = shift;
          const Sample& f = samples_[static_cast<std::size_t>(first)];
          const Sample& l = samples_[static_cast<std::size_t>(last)];
          truth.jump = StripeStretch{Vec2(f.u, f.v), Vec2(l.u, l.v)};
        }
      }
    }
    if (dropped) {  // compact, breaking the runs where samples went missing
      int k = 0;
      bool brk = false;
      for (int i = 0; i < n; ++i) {
        Sample s = samples_[static_cast<std::size_t>(i)];
        if (s.flags & kDrop) {
          brk = true;
          continue;
        }
        if (brk) s.flags |= kStart;
        brk = false;
        samples_[static_cast<std::size_t>(k++)] = s;
      }
      n = k;
      truth.stripe_samples_drawn = n;
    }
    use_stripe_profile(true);
    raster_polyline(samples_.data(), n, sigma);
    use_stripe_profile(false);
    if (p_.ghost_line > 0 && n > 1) {
      // A faint second line: the drawn stripe shifted in v, dimmer and (by default) wider.
      // Its brightness wanders along it (a smooth factor 0 .. 1.5, correlated over about
      // 150 px, zero over about two thirds of the stripe): real second lines cover a part.
      const auto dv = static_cast<float>(p_.ghost_offset_px);
      const auto g = static_cast<float>(p_.ghost_line);
      Rng rng(p_.seed, frame_index, kStreamGhost);
      const double off = rng.uniform(0, kSpeckleN);
      const double per_px = 2.3 / 150.0;
      for (int i = 0; i < n; ++i) {
        Sample& s = samples_[static_cast<std::size_t>(i)];
        const float e = along_stripe(speckle_table_, off, s.arc, per_px);
        s.v += dv;
        s.amp *= g * std::clamp(1.5f * (e - 0.4f), 0.0f, 1.5f);
      }
      const float gs = p_.ghost_width_px > 0
                           ? static_cast<float>(p_.ghost_width_px / (2.0 * std::sqrt(2.0 * std::log(2.0))))
                           : sigma * 1.6f;
      raster_polyline(samples_.data(), n, std::max(gs, 0.2f));
      truth.effects.ghost_line = true;
    }
  }

  // Reflections: ghost lines.
  if (p_.reflections > 0) {
    for (int i = 0; i < stripe.mirror_count; ++i) {
      const int ng = build_ghost_samples(stripe, stripe.mirrors[static_cast<std::size_t>(i)],
                                         cam_T_base, cam_section);
      if (ng > 1) {
        raster_polyline(samples_.data(), ng, sigma * 1.6f);
        truth.effects.reflections = true;
      }
    }
  }

  // Glare centre: the torch tip, projected without distortion (it is usually outside the
  // field of view, where the distortion polynomial means nothing).
  Vec2 gc;
  if (p_.glare_center_px) {
    gc = *p_.glare_center_px;
  } else {
    const Vec3 tip = torch_tip_base_mm.value_or(stripe.seam_base_mm - 50.0 * stripe.frame.t);
    Vec3 pc = cam_T_base * tip;
    pc.z() = std::max(pc.z(), 1.0);
    const Intrinsics& k = cam_.intrinsics();
    gc = Vec2(k.fx_px * pc.x() / pc.z() + k.cx_px, k.fy_px * pc.y() / pc.z() + k.cy_px);
    const double lim = 4.0 * std::max(w_, h_);
    gc = gc.cwiseMax(Vec2(-lim, -lim)).cwiseMin(Vec2(lim, lim));
  }
  truth.glare_center_px = gc;

  if (p_.spatter > 0 && arc_light_) draw_spatter(gc, truth);

  bool glare = false;
  if (p_.arc_glare > 0 && arc_light_) {
    Rng rng(p_.seed, frame_index, kStreamGlare);
    const double flicker = rng.uniform(0.8, 1.2);
    const double ra = 0.28 * h_ * rng.uniform(0.9, 1.1), rb = 0.9 * h_;
    glare_amp_a_ = static_cast<float>(p_.arc_glare * 900.0 * flicker * kScaleD);
    glare_amp_b_ = static_cast<float>(p_.arc_glare * 60.0 * flicker * kScaleD);
    for (int x = 0; x < w_; ++x) {
      const double d = x - gc.x();
      glare_col_a_[static_cast<std::size_t>(x)] = static_cast<float>(std::exp(-d * d / (2 * ra * ra)));
      glare_col_b_[static_cast<std::size_t>(x)] = static_cast<float>(std::exp(-d * d / (2 * rb * rb)));
    }
    for (int y = 0; y < h_; ++y) {
      const double d = y - gc.y();
      glare_row_a_[static_cast<std::size_t>(y)] =
          glare_amp_a_ * static_cast<float>(std::exp(-d * d / (2 * ra * ra)));
      glare_row_b_[static_cast<std::size_t>(y)] =
          glare_amp_b_ * static_cast<float>(std::exp(-d * d / (2 * rb * rb)));
    }
    glare = true;
    truth.effects.arc_glare = true;
  }
  truth.effects.pixel_noise = p_.pixel_noise > 0;
  if (p_.speckle_grain > 0) truth.effects.speckle = true;

  compose(frame_index, out, glare);
  if (truth.corrupt_kind == CorruptKind::torn) corrupt_frame(CorruptKind::torn, frame_index, out);
}

}  // namespace seamtrack::sim
