#pragma once
// Pixel conversions of the camera backends (Aravis, V4L2) into the 8-bit mono Image8 the
// pipeline works on. Pure functions on raw frame memory: no allocation, no exceptions, so they
// run in the steady state (Camera::grab) and are unit-tested without a device.
//
// Formats (all little-endian, as GenICam PFNC and V4L2 define them):
//   mono8       1 byte per pixel (GenICam Mono8, V4L2 GREY).
//   mono16(b)   2 bytes per pixel, the low `b` bits significant (b = 10, 12, 16: GenICam
//               Mono10/Mono12/Mono16 unpacked, V4L2 Y10/Y12/Y16). Converted by keeping the top
//               8 significant bits (v >> (b - 8)); a value above 2^b - 1 (garbage in the unused
//               high bits) saturates at 255.
//   yuyv        4 bytes per 2 pixels, Y0 U Y1 V (V4L2 YUYV): the luma is kept.
#include "seamtrack/hal/image.hpp"

#include <cstddef>
#include <cstdint>

namespace seamtrack::hal {

enum class RawFormat : std::uint8_t { mono8, mono10, mono12, mono16, yuyv };
const char* to_string(RawFormat f);

/// Bytes per pixel of a raw format (yuyv: 2).
int bytes_per_pixel(RawFormat f);
/// Significant bits of a mono format (8, 10, 12, 16; yuyv: 8).
int significant_bits(RawFormat f);

/// One pixel of a 16-bit container with `bits` significant bits, to 8 bits.
inline std::uint8_t mono16_to_8(std::uint16_t v, int bits) noexcept {
  const std::uint32_t shifted = static_cast<std::uint32_t>(v) >> (bits - 8);
  return shifted > 255u ? std::uint8_t{255} : static_cast<std::uint8_t>(shifted);
}

/// Converts the region (x0, y0, dst.width x dst.height) of a raw frame of `src_width` x
/// `src_height` pixels whose rows are `src_stride` bytes apart into dst (already allocated).
/// For yuyv, x0 must be even. Returns false (and touches nothing) when the region does not lie
/// inside the source, the stride is too small for src_width, or `src_bytes` is too small.
bool convert_to_mono8(RawFormat f, const std::uint8_t* src, std::size_t src_bytes, int src_width,
                      int src_height, std::size_t src_stride, int x0, int y0, Image8& dst) noexcept;

/// Bytes a raw frame of w x h pixels needs at the given row stride.
std::size_t raw_frame_bytes(RawFormat f, int w, int h, std::size_t stride) noexcept;

}  // namespace seamtrack::hal
