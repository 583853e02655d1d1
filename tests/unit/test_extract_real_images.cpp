// The extractor on real laser-stripe images (../shared/data/real-stripes): every image
// labelled by eye in tests/data/real-stripes-labels.json (the joint, the seam point a torch
// would aim at and a tolerance, or "refuse" when the image shows no single seam) is run
// through the whole per-frame extraction as `seamtrack extract --joint J IMAGE` runs it:
// no cell config (so either mounting), an independent first frame, one set of default
// parameters for all. Each labelled answer must be within its tolerance, each "refuse" must
// be refused with a reason, and no answer may be wrong. Without the data the tests fail when
// CI=true and are skipped loudly elsewhere.
#include "seamtrack/extract/extractor.hpp"

#include "test_support.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace {

using namespace seamtrack;
using namespace seamtrack::extract;

const std::string kData = test::real_stripes_dir() + "/";
const std::string kLabels = std::string(SEAMTRACK_SOURCE_DIR) + "/tests/data/real-stripes-labels.json";

// True when the data is there; otherwise fails (CI) or reports the skip.
bool have_data() { return test::have_real_stripes("the extractor's answers on the real images"); }

Joint joint_of(const std::string& s) {
  if (s == "v_groove") return Joint::v_groove;
  if (s == "fillet") return Joint::fillet;
  if (s == "lap") return Joint::lap;
  if (s == "butt") return Joint::butt;
  throw std::runtime_error("unknown joint " + s);
}

struct Outcome {
  bool read = false;
  bool valid = false;
  std::string reason;
  Vec2 seam = Vec2::Zero();
  double confidence = 0;
  Vec2 runner_up = Vec2::Zero();
  double runner_up_score = 0;
};

Outcome run(const std::string& file, Joint joint) {
  Outcome o;
  const cv::Mat img = cv::imread(kData + file, cv::IMREAD_GRAYSCALE);
  if (img.empty()) return o;
  o.read = true;
  Extractor x(joint, img.cols, img.rows);
  const GrayView view{img.data, img.cols, img.rows, static_cast<int>(img.step[0])};
  const ExtractResult& r = x.process(view);
  o.valid = r.valid;
  o.reason = r.reason;
  o.seam = r.seam_px;
  o.confidence = r.features.confidence;
  o.runner_up = r.features.runner_up_px;
  o.runner_up_score = r.features.runner_up_score;
  return o;
}

nlohmann::json labels() {
  std::ifstream in(kLabels);
  if (!in) throw std::runtime_error("cannot read " + kLabels);
  return nlohmann::json::parse(in)["images"];
}

// The done-when of issue 20: at least 11 of the 13 answered within the label's tolerance,
// the rest refused with a reason, none answered wrong.
TEST(ExtractRealImages, EveryLabelledImageAnsweredWithinItsToleranceOrRefused) {
  if (!have_data()) return;
  const nlohmann::json L = labels();
  ASSERT_EQ(L.size(), 13u);
  int right = 0, refused = 0, wrong = 0, refuse_ok = 0;
  for (const auto& [file, lab] : L.items()) {
    const Joint joint = joint_of(lab["joint"].get<std::string>());
    const Outcome o = run(file, joint);
    ASSERT_TRUE(o.read) << file;
    const bool refuse = lab.value("refuse", false);
    if (refuse) {
      EXPECT_FALSE(o.valid) << file << ": shows no single seam but answered (" << o.seam.transpose() << ")";
      if (!o.valid) {
        EXPECT_FALSE(o.reason.empty()) << file;
        ++refuse_ok;
      } else {
        ++wrong;
      }
      std::printf("%-14s %-8s refuse: %s\n", file.c_str(), lab["joint"].get<std::string>().c_str(),
                  o.valid ? "ANSWERED (wrong)" : o.reason.c_str());
      continue;
    }
    const Vec2 want(lab["seam_px"][0].get<double>(), lab["seam_px"][1].get<double>());
    const double tol = lab["tol_px"].get<double>();
    if (!o.valid) {
      ++refused;
      EXPECT_FALSE(o.reason.empty()) << file;
      std::printf("%-14s %-8s refused: %s\n", file.c_str(), lab["joint"].get<std::string>().c_str(), o.reason.c_str());
      continue;
    }
    const double err = (o.seam - want).norm();
    std::printf("%-14s %-8s (%7.1f, %6.1f) label (%5.0f, %4.0f) err %5.1f px tol %3.0f  conf %.2f  runner-up (%6.1f, %6.1f) %.2f\n",
                file.c_str(), lab["joint"].get<std::string>().c_str(), o.seam.x(), o.seam.y(), want.x(),
                want.y(), err, tol, o.confidence, o.runner_up.x(), o.runner_up.y(), o.runner_up_score);
    if (err <= tol) {
      ++right;
    } else {
      ++wrong;
      ADD_FAILURE() << file << ": answered " << o.seam.transpose() << ", " << err << " px from the label "
                    << want.transpose() << " (tolerance " << tol << ")";
    }
  }
  std::printf("real images: %d answered right, %d refused (labelled answerable), %d of the 'refuse' refused, %d wrong\n",
              right, refused, refuse_ok, wrong);
  EXPECT_EQ(wrong, 0);
  EXPECT_GE(right, 11);
}

// The same images turned upside down (the sensor mounted the other way round): the same joint
// found, its seam point transformed with the image. Mirrored left-right: the same, or (at most
// one image) refused.
TEST(ExtractRealImages, FlippedImagesGiveTheFlippedAnswer) {
  if (!have_data()) return;
  const nlohmann::json L = labels();
  int compared = 0, refused_lr = 0;
  for (const auto& [file, lab] : L.items()) {
    if (lab.value("refuse", false)) continue;
    const Joint joint = joint_of(lab["joint"].get<std::string>());
    const Outcome o = run(file, joint);
    if (!o.valid) continue;
    const cv::Mat img = cv::imread(kData + file, cv::IMREAD_GRAYSCALE);
    for (const int code : {0, 1}) {  // 0: upside down, 1: left-right
      cv::Mat f;
      cv::flip(img, f, code);
      Extractor x(joint, f.cols, f.rows);
      const GrayView view{f.data, f.cols, f.rows, static_cast<int>(f.step[0])};
      const ExtractResult& r = x.process(view);
      const Vec2 want = code == 0 ? Vec2(o.seam.x(), img.rows - 1 - o.seam.y())
                                  : Vec2(img.cols - 1 - o.seam.x(), o.seam.y());
      if (!r.valid) {
        // Upside down is the other mounting, which the models must handle; mirrored
        // left-right a joint may be refused (the models are not symmetric in every check),
        // never answered elsewhere.
        EXPECT_NE(code, 0) << file << " upside down: " << r.reason;
        std::printf("%s mirrored left-right: refused (%s)\n", file.c_str(), r.reason);
        ++refused_lr;
        continue;
      }
      EXPECT_LT((r.seam_px - want).norm(), 3.0) << file << " flipped " << code << ": " << r.seam_px.transpose()
                                                << " want " << want.transpose();
      ++compared;
    }
  }
  EXPECT_GE(compared, 20);
  EXPECT_LE(refused_lr, 1);
}

}  // namespace
