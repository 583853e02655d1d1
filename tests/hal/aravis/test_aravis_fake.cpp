// The Aravis backend against Aravis's in-process Fake camera (camera.aravis.interfaces: fake,
// device Fake_1). GigEVision and USB3Vision stay disabled in this process, so no test ever
// broadcasts a discovery packet. Every wait is bounded by a grab deadline.
#include "aravis_camera.hpp"
#include "seamtrack/hal/backend_factories.hpp"
#include "test_support.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

namespace {

namespace cfg = seamtrack::config;
namespace hal = seamtrack::hal;
using ::testing::HasSubstr;
using seamtrack::test::kMinimalCell;
using seamtrack::test::replaced;

struct FakeCell {
  std::string device_id = "Fake_1";
  std::string pixel_format = "Mono8";
  int roi_x = 16, roi_y = 8, roi_w = 64, roi_h = 32;
  double rate_hz = 100;
  double exposure_us = 10000;  // the Fake's test pattern is unscaled at exactly 10 ms
  std::string trigger = "free_run";
};

cfg::CellConfig fake_cell(const FakeCell& f = {}) {
  char camera[1024];
  std::snprintf(camera, sizeof camera,
                "  backend: aravis\n  width_px: 1536\n  height_px: 1024\n"
                "  roi: {x_px: %d, y_px: %d, width_px: %d, height_px: %d}\n"
                "  frame_rate_hz: %g\n  exposure_us: %g\n  frame_timeout_ms: 200\n  trigger: %s\n"
                "  buffer_count: 4\n"
                "  aravis:\n    device_id: %s\n    interfaces: fake\n    pixel_format: %s\n"
                "    trigger_source: Line0\n",
                f.roi_x, f.roi_y, f.roi_w, f.roi_h, f.rate_hz, f.exposure_us, f.trigger.c_str(), f.device_id.c_str(),
                f.pixel_format.c_str());
  const auto r = cfg::parse_cell_config(
      replaced(kMinimalCell, "  backend: sim\n  width_px: 1536\n  height_px: 1024\n", camera), "fake.yaml");
  EXPECT_TRUE(r.ok()) << (r.errors.empty() ? "" : r.errors.front().to_string());
  return r.config.value_or(cfg::CellConfig{});
}

hal::CameraSettings settings_of(const cfg::CellConfig& c) {
  hal::CameraSettings s;
  s.roi_x_px = c.camera.roi.x_px;
  s.roi_y_px = c.camera.roi.y_px;
  s.roi_width_px = c.camera.roi.width_px;
  s.roi_height_px = c.camera.roi.height_px;
  s.exposure_s = c.camera.exposure_s;
  s.gain_db = c.camera.gain_db;
  s.frame_rate_hz = c.camera.frame_rate_hz;
  s.hardware_trigger = c.camera.trigger == cfg::TriggerMode::hardware;
  return s;
}

struct Grabbed {
  hal::CameraStatus status;
  hal::FrameMeta meta;
};

Grabbed grab(hal::Camera& cam, hal::Clock& clock, hal::Image8& img, double timeout_s = 0.5) {
  Grabbed g{};
  g.status = cam.grab(clock.now_s() + timeout_s, img, g.meta);
  return g;
}

TEST(AravisFake, FramesHaveTheConfiguredRoiFormatAndIncreasingTimesAndSequence) {
  hal::WallClock clock;
  const cfg::CellConfig cell = fake_cell();
  std::string err;
  auto cam = hal::make_aravis_camera(cell, clock, err);
  ASSERT_TRUE(cam) << err;
  const hal::StartupStatus o = cam->open(settings_of(cell));
  ASSERT_TRUE(o) << o.message;
  EXPECT_EQ(cam->width(), 64);
  EXPECT_EQ(cam->height(), 32);
  ASSERT_TRUE(cam->start());
  hal::Image8 img(cam->width(), cam->height());
  std::vector<hal::FrameMeta> metas;
  for (int i = 0; i < 20; ++i) {
    const Grabbed g = grab(*cam, clock, img);
    ASSERT_EQ(g.status, hal::CameraStatus::ok) << cam->last_error();
    EXPECT_EQ(g.meta.status, hal::CameraStatus::ok);
    EXPECT_LE(g.meta.t_s, clock.now_s() + 1e-6);
    EXPECT_GT(g.meta.t_s, clock.now_s() - 0.1) << "a time stamp more than 100 ms old";
    // The Fake's diagonal ramp: (x + y + frame id) % 255, in ROI coordinates.
    const auto fid = static_cast<int>(g.meta.sequence % 65535);
    if (i == 0) {
      int bad = 0;
      for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) bad += img.at(x, y) != (x + y + fid) % 255;
      EXPECT_EQ(bad, 0) << "pixels differ from the Fake camera's Mono8 pattern";
    }
    metas.push_back(g.meta);
  }
  for (std::size_t i = 1; i < metas.size(); ++i) {
    EXPECT_GT(metas[i].sequence, metas[i - 1].sequence);
    EXPECT_GT(metas[i].t_s, metas[i - 1].t_s);
  }
  const double span = metas.back().t_s - metas.front().t_s;
  const double rate = static_cast<double>(metas.size() - 1) / span;
  const auto frames = metas.back().sequence - metas.front().sequence;
  std::printf("Fake camera: %zu frames, sequence %llu … %llu, t_s %.6f … %.6f, %.2f Hz (configured 100 Hz)\n",
              metas.size(), static_cast<unsigned long long>(metas.front().sequence),
              static_cast<unsigned long long>(metas.back().sequence), metas.front().t_s, metas.back().t_s, rate);
  EXPECT_EQ(frames, metas.size() - 1) << "frames were lost";
  EXPECT_NEAR(rate, 100.0, 25.0);
  cam->stop();
  const Grabbed after = grab(*cam, clock, img, 0.05);
  EXPECT_EQ(after.status, hal::CameraStatus::not_streaming);
  EXPECT_THAT(cam->last_error(), HasSubstr("not streaming"));
}

// camera.auto_exposure's set_exposure on a camera we did not write: the Fake scales its test
// pattern by 1 + log10(ExposureTime / 10 ms) (arv_fake_camera_diagonal_ramp), so 5 ms gives
// frames at 0.699 of the 10 ms brightness.
TEST(AravisFake, SetExposureWhileStreamingDarkensTheFrames) {
  hal::WallClock clock;
  const cfg::CellConfig cell = fake_cell();
  std::string err;
  auto cam = hal::make_aravis_camera(cell, clock, err);
  ASSERT_TRUE(cam) << err;
  EXPECT_FALSE(cam->has_exposure_control());
  EXPECT_FALSE(cam->set_exposure(5e-3));
  EXPECT_THAT(cam->last_error(), HasSubstr("before open()"));
  ASSERT_TRUE(cam->open(settings_of(cell)));
  EXPECT_TRUE(cam->has_exposure_control());
  ASSERT_TRUE(cam->start());
  hal::Image8 img(cam->width(), cam->height());
  // The share of the unscaled pattern (x + y + frame id) % 255 a frame holds.
  auto brightness = [&](const hal::FrameMeta& m) {
    const auto fid = static_cast<int>(m.sequence % 65535);
    double got = 0, full = 0;
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x) {
        got += img.at(x, y);
        full += (x + y + fid) % 255;
      }
    return got / full;
  };
  Grabbed g = grab(*cam, clock, img);
  ASSERT_EQ(g.status, hal::CameraStatus::ok) << cam->last_error();
  EXPECT_NEAR(brightness(g.meta), 1.0, 0.01);
  ASSERT_TRUE(cam->set_exposure(5e-3)) << cam->last_error();
  double share = 1;
  for (int i = 0; i < 10 && share > 0.85; ++i) {  // a frame or two may have been exposed before
    g = grab(*cam, clock, img);
    ASSERT_EQ(g.status, hal::CameraStatus::ok) << cam->last_error();
    share = brightness(g.meta);
  }
  EXPECT_NEAR(share, 1.0 + std::log10(0.5), 0.01);
  EXPECT_FALSE(cam->set_exposure(-1));
  EXPECT_FALSE(cam->set_exposure(std::numeric_limits<double>::quiet_NaN()));
  EXPECT_THAT(cam->last_error(), HasSubstr("positive number of seconds"));
  cam->stop();
}

TEST(AravisFake, Mono16IsConvertedToItsTop8Bits) {
  hal::WallClock clock;
  FakeCell f;
  f.pixel_format = "Mono16";
  const cfg::CellConfig cell = fake_cell(f);
  hal::AravisCamera cam(cell, clock);
  const hal::StartupStatus o = cam.open(settings_of(cell));
  ASSERT_TRUE(o) << o.message;
  EXPECT_EQ(cam.raw_format(), hal::RawFormat::mono16);
  ASSERT_TRUE(cam.start());
  hal::Image8 img(cam.width(), cam.height());
  const Grabbed g = grab(cam, clock, img);
  ASSERT_EQ(g.status, hal::CameraStatus::ok) << cam.last_error();
  // The Fake's Mono16 ramp: (256 * (x + y + frame id)) % 65535; 8 bits = that >> 8.
  const auto fid = static_cast<long>(g.meta.sequence);
  int bad = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const long v16 = (256 * (x + y + fid)) % 65535;
      bad += img.at(x, y) != static_cast<std::uint8_t>(v16 >> 8);
    }
  EXPECT_EQ(bad, 0) << "pixels differ from the Fake camera's Mono16 pattern >> 8";
}

TEST(AravisFake, AStoppedStreamIsATimeoutAndRecovers) {
  hal::WallClock clock;
  const cfg::CellConfig cell = fake_cell();
  hal::AravisCamera cam(cell, clock);
  ASSERT_TRUE(cam.open(settings_of(cell)));
  ASSERT_TRUE(cam.start());
  hal::Image8 img(cam.width(), cam.height());
  ASSERT_EQ(grab(cam, clock, img).status, hal::CameraStatus::ok) << cam.last_error();
  cam.pause_stream_for_test();
  // Frames already received may still come out; then nothing.
  hal::CameraStatus st = hal::CameraStatus::ok;
  double waited = 0, late = 0;
  for (int i = 0; i < 10 && st == hal::CameraStatus::ok; ++i) {
    const double t0 = clock.now_s(), deadline = t0 + 0.05;
    hal::FrameMeta m;
    st = cam.grab(deadline, img, m);
    waited = clock.now_s() - t0;
    late = clock.now_s() - deadline;
    if (st != hal::CameraStatus::ok) {
      EXPECT_EQ(m.status, st);
    }
  }
  EXPECT_EQ(st, hal::CameraStatus::timeout);
  EXPECT_THAT(cam.last_error(), HasSubstr("no frame before the deadline"));
  EXPECT_GE(waited, 0.045);
  EXPECT_LT(late, 0.05) << "grab overran its deadline";
  cam.resume_stream_for_test();
  const Grabbed g = grab(cam, clock, img);
  EXPECT_EQ(g.status, hal::CameraStatus::ok) << cam.last_error();
}

TEST(AravisFake, APassedDeadlineReturnsAtOnce) {
  hal::WallClock clock;
  const cfg::CellConfig cell = fake_cell();
  hal::AravisCamera cam(cell, clock);
  ASSERT_TRUE(cam.open(settings_of(cell)));
  ASSERT_TRUE(cam.start());
  hal::Image8 img(cam.width(), cam.height());
  cam.pause_stream_for_test();
  for (int i = 0; i < 10; ++i) (void)grab(cam, clock, img, 0.02);  // drain
  hal::FrameMeta m;
  const double t0 = clock.now_s();
  EXPECT_EQ(cam.grab(t0 - 1.0, img, m), hal::CameraStatus::timeout);
  EXPECT_LT(clock.now_s() - t0, 0.01);
}

TEST(AravisFake, ControlLostIsDisconnected) {
  hal::WallClock clock;
  const cfg::CellConfig cell = fake_cell();
  hal::AravisCamera cam(cell, clock);
  ASSERT_TRUE(cam.open(settings_of(cell)));
  ASSERT_TRUE(cam.start());
  hal::Image8 img(cam.width(), cam.height());
  ASSERT_EQ(grab(cam, clock, img).status, hal::CameraStatus::ok);
  cam.emit_control_lost_for_test();
  const Grabbed g = grab(cam, clock, img);
  EXPECT_EQ(g.status, hal::CameraStatus::disconnected);
  EXPECT_EQ(g.meta.status, hal::CameraStatus::disconnected);
  EXPECT_THAT(cam.last_error(), HasSubstr("control of camera 'Fake_1' lost"));
  // A new open() (the supervisor's restart) starts afresh.
  ASSERT_TRUE(cam.open(settings_of(cell)));
  ASSERT_TRUE(cam.start());
  EXPECT_EQ(grab(cam, clock, img).status, hal::CameraStatus::ok) << cam.last_error();
}

TEST(AravisFake, AWrongDeviceIdIsAClearStartupError) {
  hal::WallClock clock;
  FakeCell f;
  f.device_id = "Basler-00000000";
  const cfg::CellConfig cell = fake_cell(f);
  hal::AravisCamera cam(cell, clock);
  const double t0 = clock.now_s();
  const hal::StartupStatus o = cam.open(settings_of(cell));
  EXPECT_LT(clock.now_s() - t0, 5.0);
  ASSERT_FALSE(o);
  EXPECT_THAT(o.message, HasSubstr("camera.aravis: camera 'Basler-00000000' not found"));
  EXPECT_THAT(o.message, HasSubstr("camera.aravis.interfaces: fake"));
  EXPECT_THAT(o.message, HasSubstr("arv-tool-0.8"));
  EXPECT_FALSE(cam.start());
}

TEST(AravisFake, AnUnsupportedPixelFormatNamesWhatTheCameraOffers) {
  hal::WallClock clock;
  FakeCell f;
  f.pixel_format = "Mono12";  // the Fake offers Mono8 and Mono16 (and colour formats)
  const cfg::CellConfig cell = fake_cell(f);
  hal::AravisCamera cam(cell, clock);
  const hal::StartupStatus o = cam.open(settings_of(cell));
  ASSERT_FALSE(o);
  EXPECT_THAT(o.message, HasSubstr("pixel format Mono12 (camera.aravis.pixel_format) is not supported"));
  EXPECT_THAT(o.message, HasSubstr("Mono16"));
}

TEST(AravisFake, SettingsOutsideTheCamerasRangeAreStartupErrors) {
  hal::WallClock clock;
  {
    const cfg::CellConfig cell = fake_cell();
    hal::CameraSettings s = settings_of(cell);
    s.roi_x_px = 2040;  // the Fake's sensor is 2048 wide (as if camera.width_px were wrong)
    hal::AravisCamera cam(cell, clock);
    const hal::StartupStatus o = cam.open(s);
    ASSERT_FALSE(o);
    EXPECT_THAT(o.message, HasSubstr("the ROI 64x32 at (2040, 8) (camera.roi) is outside the camera's sensor of "
                                     "2048x2048"));
  }
  {
    const cfg::CellConfig cell = fake_cell();
    hal::CameraSettings s = settings_of(cell);
    s.gain_db = 40;  // the Fake's gain goes to 10
    hal::AravisCamera cam(cell, clock);
    const hal::StartupStatus o = cam.open(s);
    ASSERT_FALSE(o);
    EXPECT_THAT(o.message, HasSubstr("gain 40 dB (camera.gain_db) is outside the camera's range"));
  }
}

TEST(AravisFake, HardwareTriggerUsesTheConfiguredSource) {
  hal::WallClock clock;
  FakeCell f;
  f.trigger = "hardware";
  cfg::CellConfig cell = fake_cell(f);
  {
    hal::AravisCamera cam(cell, clock);
    const hal::StartupStatus o = cam.open(settings_of(cell));
    ASSERT_TRUE(o) << o.message;  // Line0 exists on the Fake
  }
  cell.camera.aravis->trigger_source = "Line7";
  hal::AravisCamera cam(cell, clock);
  const hal::StartupStatus o = cam.open(settings_of(cell));
  ASSERT_FALSE(o);
  EXPECT_THAT(o.message, HasSubstr("'Line7' (camera.aravis.trigger_source)"));
  EXPECT_THAT(o.message, HasSubstr("Line0"));
}

TEST(AravisFake, GrabIntoAWronglySizedImageIsAnError) {
  hal::WallClock clock;
  const cfg::CellConfig cell = fake_cell();
  hal::AravisCamera cam(cell, clock);
  ASSERT_TRUE(cam.open(settings_of(cell)));
  ASSERT_TRUE(cam.start());
  hal::Image8 wrong(10, 10);
  hal::FrameMeta m;
  EXPECT_EQ(cam.grab(clock.now_s() + 0.2, wrong, m), hal::CameraStatus::error);
  EXPECT_THAT(cam.last_error(), HasSubstr("expected 64x32"));
}

TEST(AravisFrameIds, SixteenBitIdsWrapIntoAnIncreasingSequence) {
  hal::FrameIdUnwrapper u;
  EXPECT_EQ(u.next(65533), 65533u);
  EXPECT_EQ(u.next(65534), 65534u);
  EXPECT_EQ(u.next(65535), 65535u);
  EXPECT_EQ(u.next(1), 65536u);  // GigE Vision ids skip 0
  EXPECT_EQ(u.next(3), 65538u);  // a gap stays a gap (a lost frame)
  // A restart of the device's count keeps the sequence going up.
  EXPECT_EQ(u.next(1), 65538u + 1);
  u.reset();
  EXPECT_EQ(u.next(7), 7u);
}

TEST(AravisTime, ASourceStampIsMappedByItsAge) {
  EXPECT_DOUBLE_EQ(hal::to_cell_time(10.0, 1000.5, 1000.25), 9.75);
  EXPECT_DOUBLE_EQ(hal::to_cell_time(10.0, 1000.0, 1000.5), 10.0);  // from the future: now
}

TEST(AravisFactory, TheFactoryRefusesACellWithoutAravisSettings) {
  hal::WallClock clock;
  cfg::CellConfig cell = fake_cell();
  cell.camera.aravis.reset();
  std::string err;
  EXPECT_FALSE(hal::make_aravis_camera(cell, clock, err));
  EXPECT_THAT(err, HasSubstr("camera.aravis"));
}

}  // namespace
