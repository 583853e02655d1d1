#include "seamtrack/locate/file_depth_camera.hpp"

#include "seamtrack/locate/locate.hpp"

namespace seamtrack::locate {

hal::DepthGrab FileDepthCamera::grab_cloud(double /*timeout_s*/) {
  hal::DepthGrab g;
  CloudRead r = read_cloud(path_);
  if (!r.cloud) {
    g.error = r.error;
    return g;
  }
  g.points_mm = std::move(*r.cloud);
  g.ok = true;
  return g;
}

}  // namespace seamtrack::locate
