#pragma once
// An 8-bit mono image buffer, allocated once at start-up and then refilled in place.
// Wrap it without copying where OpenCV is wanted:
//   cv::Mat m(img.height, img.width, CV_8UC1, img.data(), img.stride);
#include <cstddef>
#include <cstdint>
#include <vector>

namespace seamtrack::hal {

class Image8 {
 public:
  Image8() = default;
  Image8(int w, int h) { allocate(w, h); }

  /// Start-up only: (re)allocates for w x h pixels, zero-filled.
  void allocate(int w, int h) {
    width = w;
    height = h;
    stride = w;
    pixels_.assign(static_cast<std::size_t>(w) * static_cast<std::size_t>(h), 0);
  }
  bool empty() const { return pixels_.empty(); }
  std::uint8_t* data() { return pixels_.data(); }
  const std::uint8_t* data() const { return pixels_.data(); }
  std::uint8_t* row(int y) { return pixels_.data() + static_cast<std::size_t>(y) * static_cast<std::size_t>(stride); }
  const std::uint8_t* row(int y) const {
    return pixels_.data() + static_cast<std::size_t>(y) * static_cast<std::size_t>(stride);
  }
  std::uint8_t& at(int x, int y) { return row(y)[x]; }
  std::uint8_t at(int x, int y) const { return row(y)[x]; }
  std::size_t size_bytes() const { return pixels_.size(); }

  int width = 0;
  int height = 0;
  int stride = 0;  // bytes per row

 private:
  std::vector<std::uint8_t> pixels_;
};

}  // namespace seamtrack::hal
