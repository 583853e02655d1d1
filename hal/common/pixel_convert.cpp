#include "seamtrack/hal/pixel_convert.hpp"

#include <cstring>

namespace seamtrack::hal {

const char* to_string(RawFormat f) {
  switch (f) {
    case RawFormat::mono8: return "mono8";
    case RawFormat::mono10: return "mono10";
    case RawFormat::mono12: return "mono12";
    case RawFormat::mono16: return "mono16";
    case RawFormat::yuyv: return "yuyv";
  }
  return "?";
}

int bytes_per_pixel(RawFormat f) {
  switch (f) {
    case RawFormat::mono8: return 1;
    case RawFormat::mono10:
    case RawFormat::mono12:
    case RawFormat::mono16:
    case RawFormat::yuyv: return 2;
  }
  return 1;
}

int significant_bits(RawFormat f) {
  switch (f) {
    case RawFormat::mono10: return 10;
    case RawFormat::mono12: return 12;
    case RawFormat::mono16: return 16;
    case RawFormat::mono8:
    case RawFormat::yuyv: return 8;
  }
  return 8;
}

std::size_t raw_frame_bytes(RawFormat f, int w, int h, std::size_t stride) noexcept {
  if (w <= 0 || h <= 0) return 0;
  const std::size_t row = static_cast<std::size_t>(w) * static_cast<std::size_t>(bytes_per_pixel(f));
  return stride * static_cast<std::size_t>(h - 1) + row;
}

bool convert_to_mono8(RawFormat f, const std::uint8_t* src, std::size_t src_bytes, int src_width,
                      int src_height, std::size_t src_stride, int x0, int y0, Image8& dst) noexcept {
  const int w = dst.width, h = dst.height;
  if (src == nullptr || dst.empty() || w <= 0 || h <= 0 || x0 < 0 || y0 < 0) return false;
  if (x0 + w > src_width || y0 + h > src_height) return false;
  if (f == RawFormat::yuyv && (x0 % 2) != 0) return false;
  const std::size_t bpp = static_cast<std::size_t>(bytes_per_pixel(f));
  if (src_stride < static_cast<std::size_t>(src_width) * bpp) return false;
  if (src_bytes < raw_frame_bytes(f, src_width, src_height, src_stride)) return false;

  const std::size_t uw = static_cast<std::size_t>(w);
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* in = src + static_cast<std::size_t>(y0 + y) * src_stride + static_cast<std::size_t>(x0) * bpp;
    std::uint8_t* out = dst.row(y);
    switch (f) {
      case RawFormat::mono8:
        std::memcpy(out, in, uw);
        break;
      case RawFormat::yuyv:
        for (std::size_t x = 0; x < uw; ++x) out[x] = in[2 * x];
        break;
      case RawFormat::mono10:
      case RawFormat::mono12:
      case RawFormat::mono16: {
        const int bits = significant_bits(f);
        for (std::size_t x = 0; x < uw; ++x) {
          const auto v = static_cast<std::uint16_t>(in[2 * x] | (in[2 * x + 1] << 8));
          out[x] = mono16_to_8(v, bits);
        }
        break;
      }
    }
  }
  return true;
}

}  // namespace seamtrack::hal
