// The pixel conversions of the camera backends (include/seamtrack/hal/pixel_convert.hpp).
#include "seamtrack/hal/pixel_convert.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

namespace {

namespace hal = seamtrack::hal;

/// A 16-bit little-endian frame of w x h with the given per-pixel values and row padding.
std::vector<std::uint8_t> frame16(int w, int h, std::size_t stride, std::uint16_t (*value)(int, int)) {
  std::vector<std::uint8_t> f(stride * static_cast<std::size_t>(h), 0xAB);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::uint16_t v = value(x, y);
      const std::size_t i = static_cast<std::size_t>(y) * stride + 2 * static_cast<std::size_t>(x);
      f[i] = static_cast<std::uint8_t>(v & 0xff);
      f[i + 1] = static_cast<std::uint8_t>(v >> 8);
    }
  return f;
}

TEST(PixelConvert, Mono16KeepsTheTopByte) {
  const auto f = frame16(4, 2, 8, [](int x, int y) { return static_cast<std::uint16_t>(0x1234 * (x + 1) + y); });
  hal::Image8 img(4, 2);
  ASSERT_TRUE(hal::convert_to_mono8(hal::RawFormat::mono16, f.data(), f.size(), 4, 2, 8, 0, 0, img));
  EXPECT_EQ(img.at(0, 0), 0x12);
  EXPECT_EQ(img.at(1, 0), 0x24);
  EXPECT_EQ(img.at(3, 1), 0x48);
  EXPECT_EQ(hal::mono16_to_8(0xffff, 16), 255);
  EXPECT_EQ(hal::mono16_to_8(0x00ff, 16), 0);
}

TEST(PixelConvert, Mono10And12KeepTheTop8SignificantBits) {
  EXPECT_EQ(hal::mono16_to_8(1023, 10), 255);
  EXPECT_EQ(hal::mono16_to_8(512, 10), 128);
  EXPECT_EQ(hal::mono16_to_8(3, 10), 0);
  EXPECT_EQ(hal::mono16_to_8(4095, 12), 255);
  EXPECT_EQ(hal::mono16_to_8(0x0800, 12), 128);
  EXPECT_EQ(hal::mono16_to_8(0x0010, 12), 1);
  // Garbage above the significant bits saturates instead of wrapping.
  EXPECT_EQ(hal::mono16_to_8(0x8000, 10), 255);
  EXPECT_EQ(hal::mono16_to_8(0x1000, 12), 255);

  const auto f = frame16(3, 1, 6, [](int x, int) { return static_cast<std::uint16_t>(x * 400); });  // 0, 400, 800
  hal::Image8 img(3, 1);
  ASSERT_TRUE(hal::convert_to_mono8(hal::RawFormat::mono10, f.data(), f.size(), 3, 1, 6, 0, 0, img));
  EXPECT_EQ(img.at(0, 0), 0);
  EXPECT_EQ(img.at(1, 0), 100);
  EXPECT_EQ(img.at(2, 0), 200);
  ASSERT_TRUE(hal::convert_to_mono8(hal::RawFormat::mono12, f.data(), f.size(), 3, 1, 6, 0, 0, img));
  EXPECT_EQ(img.at(1, 0), 25);
  EXPECT_EQ(img.at(2, 0), 50);
}

TEST(PixelConvert, YuyvKeepsTheLuma) {
  // Y0 U Y1 V for 4 pixels = 8 bytes per row, 2 rows.
  const std::vector<std::uint8_t> f = {10, 128, 20, 128, 30, 100, 40, 200, 50, 1, 60, 2, 70, 3, 80, 4};
  hal::Image8 img(4, 2);
  ASSERT_TRUE(hal::convert_to_mono8(hal::RawFormat::yuyv, f.data(), f.size(), 4, 2, 8, 0, 0, img));
  EXPECT_EQ(img.at(0, 0), 10);
  EXPECT_EQ(img.at(3, 0), 40);
  EXPECT_EQ(img.at(0, 1), 50);
  EXPECT_EQ(img.at(3, 1), 80);
  hal::Image8 crop(2, 1);
  ASSERT_TRUE(hal::convert_to_mono8(hal::RawFormat::yuyv, f.data(), f.size(), 4, 2, 8, 2, 1, crop));
  EXPECT_EQ(crop.at(0, 0), 70);
  EXPECT_EQ(crop.at(1, 0), 80);
  EXPECT_FALSE(hal::convert_to_mono8(hal::RawFormat::yuyv, f.data(), f.size(), 4, 2, 8, 1, 0, crop))
      << "an odd x offset splits a YUYV pixel pair";
}

TEST(PixelConvert, Mono8CropsTheRoiAndHonoursTheStride) {
  // 5 x 3 pixels, stride 8 (3 bytes of padding per row).
  std::vector<std::uint8_t> f(8 * 3, 0xEE);
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 5; ++x) f[static_cast<std::size_t>(y * 8 + x)] = static_cast<std::uint8_t>(10 * y + x);
  hal::Image8 roi(3, 2);
  ASSERT_TRUE(hal::convert_to_mono8(hal::RawFormat::mono8, f.data(), f.size(), 5, 3, 8, 1, 1, roi));
  EXPECT_EQ(roi.at(0, 0), 11);
  EXPECT_EQ(roi.at(2, 0), 13);
  EXPECT_EQ(roi.at(0, 1), 21);
  EXPECT_EQ(roi.at(2, 1), 23);
}

TEST(PixelConvert, RefusesWhatDoesNotFit) {
  std::vector<std::uint8_t> f(16, 0);
  hal::Image8 img(4, 4);
  EXPECT_TRUE(hal::convert_to_mono8(hal::RawFormat::mono8, f.data(), f.size(), 4, 4, 4, 0, 0, img));
  EXPECT_FALSE(hal::convert_to_mono8(hal::RawFormat::mono8, f.data(), 15, 4, 4, 4, 0, 0, img)) << "short buffer";
  EXPECT_FALSE(hal::convert_to_mono8(hal::RawFormat::mono8, f.data(), f.size(), 4, 4, 3, 0, 0, img)) << "stride";
  EXPECT_FALSE(hal::convert_to_mono8(hal::RawFormat::mono16, f.data(), f.size(), 4, 4, 8, 0, 0, img)) << "16-bit";
  hal::Image8 big(4, 4);
  EXPECT_FALSE(hal::convert_to_mono8(hal::RawFormat::mono8, f.data(), f.size(), 4, 4, 4, 1, 0, big)) << "ROI";
  EXPECT_FALSE(hal::convert_to_mono8(hal::RawFormat::mono8, nullptr, 16, 4, 4, 4, 0, 0, img));
  hal::Image8 none;
  EXPECT_FALSE(hal::convert_to_mono8(hal::RawFormat::mono8, f.data(), f.size(), 4, 4, 4, 0, 0, none));
  EXPECT_EQ(hal::raw_frame_bytes(hal::RawFormat::mono16, 4, 3, 10), 28u);  // last row unpadded
}

}  // namespace
