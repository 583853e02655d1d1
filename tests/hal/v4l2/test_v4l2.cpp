// The V4L2 backend without a camera (there is no /dev/video* here): its pure parts, and every
// start-up error path that needs no device.
#include "seamtrack/hal/backend_factories.hpp"
#include "seamtrack/hal/factory.hpp"
#include "test_support.hpp"
#include "v4l2_camera.hpp"

#include <linux/videodev2.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

namespace {

namespace cfg = seamtrack::config;
namespace hal = seamtrack::hal;
using ::testing::HasSubstr;
using seamtrack::test::kMinimalCell;
using seamtrack::test::replaced;

cfg::CellConfig v4l2_cell(const std::string& device, const std::string& format = "GREY",
                          const std::string& trigger = "free_run") {
  const std::string camera = "  backend: v4l2\n  width_px: 1536\n  height_px: 1024\n  trigger: " + trigger +
                             "\n  v4l2:\n    device: " + device + "\n    pixel_format: " + format + "\n";
  const auto r = cfg::parse_cell_config(
      replaced(kMinimalCell, "  backend: sim\n  width_px: 1536\n  height_px: 1024\n", camera), "v4l2.yaml");
  EXPECT_TRUE(r.ok()) << (r.errors.empty() ? "" : r.errors.front().to_string());
  return r.config.value_or(cfg::CellConfig{});
}

hal::StartupStatus open_v4l2(const cfg::CellConfig& cell) {
  hal::WallClock clock;
  std::string err;
  auto cam = hal::make_v4l2_camera(cell, clock, err);
  EXPECT_TRUE(cam) << err;
  if (!cam) return hal::StartupStatus::failure(err);
  hal::StartupStatus s = cam->open(hal::camera_settings(cell.camera));
  // Nothing streams after a failed open.
  hal::Image8 img(8, 8);
  hal::FrameMeta m;
  EXPECT_EQ(cam->grab(clock.now_s() + 0.01, img, m), hal::CameraStatus::not_streaming);
  EXPECT_THAT(cam->last_error(), HasSubstr("not streaming"));
  EXPECT_FALSE(cam->start());
  // No exposure control either (camera.auto_exposure is refused at start-up then).
  EXPECT_FALSE(cam->has_exposure_control());
  EXPECT_FALSE(cam->set_exposure(100e-6));
  EXPECT_THAT(cam->last_error(), HasSubstr("set_exposure before open()"));
  return s;
}

TEST(V4l2Errors, NoSuchDevice) {
  const auto s = open_v4l2(v4l2_cell("/dev/video99"));
  ASSERT_FALSE(s);
  EXPECT_THAT(s.message, HasSubstr("camera.v4l2: /dev/video99: no such device"));
  EXPECT_THAT(s.message, HasSubstr("v4l2-ctl --list-devices"));
}

TEST(V4l2Errors, ADirectoryIsNotAVideoDevice) {
  const auto s = open_v4l2(v4l2_cell("/tmp"));
  ASSERT_FALSE(s);
  EXPECT_THAT(s.message, HasSubstr("camera.v4l2: /tmp: is a directory, not a video device node"));
}

TEST(V4l2Errors, ARegularFileIsNotAVideoDevice) {
  const std::string f = (std::filesystem::temp_directory_path() / "seamtrack_v4l2_test_file").string();
  { std::ofstream(f) << "not a camera\n"; }
  const auto s = open_v4l2(v4l2_cell(f));
  std::filesystem::remove(f);
  ASSERT_FALSE(s);
  EXPECT_THAT(s.message, HasSubstr(f + ": is a regular file, not a video device node"));
}

TEST(V4l2Errors, ACharacterDeviceThatIsNotV4l2) {
  const auto s = open_v4l2(v4l2_cell("/dev/null"));
  ASSERT_FALSE(s);
  EXPECT_THAT(s.message, HasSubstr("camera.v4l2: /dev/null: not a V4L2 device (VIDIOC_QUERYCAP: "));
}

TEST(V4l2Errors, HardwareTriggerIsRefused) {
  const auto s = open_v4l2(v4l2_cell("/dev/null", "GREY", "hardware"));
  ASSERT_FALSE(s);
  EXPECT_THAT(s.message, HasSubstr("camera.trigger hardware is not supported by the V4L2 backend"));
}

TEST(V4l2Errors, DeviceNodeCheck) {
  EXPECT_EQ(hal::check_device_node("/dev/null"), "");
  EXPECT_THAT(hal::check_device_node(""), HasSubstr("camera.v4l2.device is empty"));
  EXPECT_THAT(hal::check_device_node("/nonexistent/video0"), HasSubstr("no such device"));
}

TEST(V4l2Errors, AnUnsupportedFormatNamesWhatTheDeviceOffers) {
  const std::string m = hal::format_mismatch(V4L2_PIX_FMT_Y12, 1536, 1024, V4L2_PIX_FMT_YUYV, 1536, 1024,
                                             {V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_MJPEG});
  EXPECT_EQ(m, "the device does not support pixel format Y12 (camera.v4l2.pixel_format; it offers: YUYV, MJPG)");
  const std::string sz = hal::format_mismatch(V4L2_PIX_FMT_GREY, 1536, 1024, V4L2_PIX_FMT_GREY, 1280, 720, {});
  EXPECT_THAT(sz, HasSubstr("the device set 1280x720 instead of 1536x1024 in GREY"));
  EXPECT_EQ(hal::format_mismatch(V4L2_PIX_FMT_GREY, 64, 48, V4L2_PIX_FMT_GREY, 64, 48, {}), "");
}

TEST(V4l2Formats, FourccsOfTheConfiguredFormats) {
  EXPECT_EQ(hal::fourcc_of(cfg::V4l2PixelFormat::grey), V4L2_PIX_FMT_GREY);
  EXPECT_EQ(hal::fourcc_of(cfg::V4l2PixelFormat::y10), V4L2_PIX_FMT_Y10);
  EXPECT_EQ(hal::fourcc_of(cfg::V4l2PixelFormat::y12), V4L2_PIX_FMT_Y12);
  EXPECT_EQ(hal::fourcc_of(cfg::V4l2PixelFormat::y16), V4L2_PIX_FMT_Y16);
  EXPECT_EQ(hal::fourcc_of(cfg::V4l2PixelFormat::yuyv), V4L2_PIX_FMT_YUYV);
  for (cfg::V4l2PixelFormat f : cfg::all_v4l2_pixel_formats)
    EXPECT_EQ(hal::fourcc_name(hal::fourcc_of(f)), cfg::to_string(f));  // the config's names are the fourccs
  EXPECT_EQ(hal::v4l2_raw_format(cfg::V4l2PixelFormat::y10), hal::RawFormat::mono10);
  EXPECT_EQ(hal::v4l2_raw_format(cfg::V4l2PixelFormat::yuyv), hal::RawFormat::yuyv);
  EXPECT_EQ(hal::fourcc_name(0x01020304u), "0x01020304");
}

TEST(V4l2Sequence, ThirtyTwoBitSequenceUnwraps) {
  hal::SequenceUnwrapper u;
  EXPECT_EQ(u.next(0xfffffffeu), 0xfffffffeull);
  EXPECT_EQ(u.next(0xffffffffu), 0xffffffffull);
  EXPECT_EQ(u.next(0u), 0x100000000ull);
  EXPECT_EQ(u.next(2u), 0x100000002ull);
}

}  // namespace
