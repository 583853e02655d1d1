#pragma once
// A depth camera backed by a point-cloud file (PLY, PCD, XYZ via Open3D io): every grab
// returns the file's cloud.
#include "seamtrack/hal/depth_camera.hpp"

#include <string>

namespace seamtrack::locate {

class FileDepthCamera final : public hal::DepthCamera {
 public:
  explicit FileDepthCamera(std::string path) : path_(std::move(path)) {}
  hal::DepthGrab grab_cloud(double timeout_s) override;
  std::string describe() const override { return "file " + path_; }

 private:
  std::string path_;
};

}  // namespace seamtrack::locate
