#pragma once
// Rendered benchmark frames shared by the extraction benchmarks: the reference sensor of
// config/sim-cell.yaml (fx = fy = 1500 px, 1536x1024), or a 2592x2048 one with the same field
// of view (fx scaled, principal point at its centre: the stripe covers the same part of the
// image, ~1360 columns), looking at a V-groove with moderate welding disturbances (noise,
// speckle, glare, spatter, reflections).
#include "seamtrack/core/gray_view.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/hal/image.hpp"
#include "seamtrack/sim/renderer.hpp"
#include "seamtrack/sim/workpiece.hpp"

#include <numbers>
#include <vector>

namespace seamtrack::bench {

using namespace seamtrack::sim;

inline constexpr double kDeg = std::numbers::pi / 180.0;

struct Frame {
  int width, height;
  hal::Image8 img;
  SensorModel sensor;  // the frame's camera, laser plane and hand-eye transform
  GrayView view() const { return GrayView{img.data(), img.width, img.height, img.stride}; }

  explicit Frame(bool large) : width(large ? 2592 : 1536), height(large ? 2048 : 1024), img(width, height) {
    Distortion d;
    d.model = DistortionModel::brown;
    d.k1 = -0.05;
    d.k2 = 0.02;
    const double f = 1500.0 * width / 1536.0;  // the stripe spans the same part of either sensor
    const CameraModel camera(Intrinsics{f, f, width / 2.0, height / 2.0}, d);
    const Transform tool_T_camera = transform_from_xyzrpy({-13.3927, 0, -135.946, 25 * kDeg, 0, 90 * kDeg});
    LaserPlane plane_cam;
    plane_cam.normal = tool_T_camera.inverse().linear() * Vec3::UnitX();
    plane_cam.d_mm = -50.0 + tool_T_camera.translation().x();
    JointSpec j;
    j.type = config::JointType::v_groove;
    j.groove_angle_rad = 60 * kDeg;
    j.root_gap_mm = 0.5;
    j.thickness_mm = 5;
    const Workpiece wp(SeamCurve(std::vector<Vec3>{Vec3(400, -120, 200), Vec3(400, 130, 200)}), j);
    const Transform base_T_tool = wp.tool_pose_on_seam(60);
    const Transform base_T_camera = base_T_tool * tool_T_camera;
    Stripe stripe;
    wp.intersect(plane_in_base(plane_cam, base_T_camera), 110, stripe);
    ImagingParams p;
    p.seed = 5;
    p.stripe_fwhm_px = 5;
    p.peak_gray = 320;
    p.background_gray = 6;
    p.pixel_noise = 3;
    p.speckle = 0.2;
    p.arc_glare = 0.25;
    p.spatter = 0.5;
    p.reflections = 0.5;
    sensor = SensorModel(camera, plane_cam, tool_T_camera);
    StripeRenderer r(camera, width, height, p);
    FrameTruth truth;
    r.render(stripe, base_T_camera, 1, img, truth, Vec3(base_T_tool.translation()));
  }
};

inline const Frame& frame(bool large) {
  static const Frame small(false), big(true);
  return large ? big : small;
}

}  // namespace seamtrack::bench
