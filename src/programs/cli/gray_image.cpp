#include "gray_image.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <filesystem>

namespace seamtrack::cli {

bool read_gray(const std::string& file, cv::Mat& out, std::string& why) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) {
    why = "cannot read image: no such file";
    return false;
  }
  const cv::Mat m = cv::imread(file, cv::IMREAD_UNCHANGED);
  if (m.empty()) {
    why = "cannot read image: not an image format OpenCV can decode";
    return false;
  }
  if (m.depth() != CV_8U) {
    why = "not an 8-bit image (" + std::to_string(m.elemSize1() * 8) + "-bit samples; expected 8-bit mono)";
    return false;
  }
  if (m.channels() == 1) {
    out = m;
  } else if (m.channels() == 3) {
    cv::cvtColor(m, out, cv::COLOR_BGR2GRAY);
  } else if (m.channels() == 4) {
    cv::cvtColor(m, out, cv::COLOR_BGRA2GRAY);
  } else {
    why = "unsupported image with " + std::to_string(m.channels()) + " channels (expected 8-bit mono)";
    return false;
  }
  if (!out.isContinuous()) out = out.clone();
  return true;
}

}  // namespace seamtrack::cli
