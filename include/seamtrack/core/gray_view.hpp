#pragma once
// A read-only view of an 8-bit mono image (pixels owned elsewhere). Row y starts at
// data + y * stride. Integer (u, v) is the centre of pixel column u, row v (OpenCV's).
#include <cstdint>

namespace seamtrack {

struct GrayView {
  const std::uint8_t* data = nullptr;
  int width = 0;
  int height = 0;
  int stride = 0;  // bytes per row

  const std::uint8_t* row(int y) const { return data + static_cast<long>(y) * stride; }
  std::uint8_t at(int u, int v) const { return row(v)[u]; }
  bool empty() const { return data == nullptr || width <= 0 || height <= 0; }
};

}  // namespace seamtrack
