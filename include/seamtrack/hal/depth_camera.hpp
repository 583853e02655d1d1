#pragma once
// An RGB-D (depth) camera that gives a point cloud for workpiece localisation (MULTI §3.2.2).
// A real backend (librealsense, Azure Kinect, a structured-light sensor...) implements
// grab_cloud(); FileDepthCamera (seamtrack_locate) reads a PLY/PCD file, as `seamtrack
// locate` does. Clouds are in the camera frame (z forward, mm); the caller knows where the
// camera was (robot pose times hand-eye) and passes base_T_camera to the localiser.
#include "seamtrack/core/pose.hpp"

#include <string>
#include <vector>

namespace seamtrack::hal {

struct DepthGrab {
  bool ok = false;
  std::string error;             // why not ok
  std::vector<Vec3> points_mm;   // camera frame
};

class DepthCamera {
 public:
  virtual ~DepthCamera() = default;
  /// One cloud; never throws. timeout_s bounds a real camera's wait.
  virtual DepthGrab grab_cloud(double timeout_s) = 0;
  virtual std::string describe() const = 0;
};

}  // namespace seamtrack::hal
