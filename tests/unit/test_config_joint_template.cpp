// joint.template (issue 20): the joint model's template in the cell config. Defaults equal to
// the extractor's own, valid values mapped into FeatureParams by extractor_params(), and every
// error path: wrong type, out of range, unknown key or choice, a key given for a joint type it
// does not apply to, the checks across keys.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/extract/features.hpp"
#include "seamtrack/runtime/extraction.hpp"
#include "test_support.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace cfg = seamtrack::config;
namespace ex = seamtrack::extract;
using seamtrack::test::joined;
using seamtrack::test::kMinimalCell;
using seamtrack::test::replaced;
using ::testing::HasSubstr;
using ::testing::StartsWith;

constexpr double kDeg = 3.14159265358979323846 / 180.0;

/// kMinimalCell with joint.type `type` and the template mapping's lines `lines` (each
/// "key: value"); the template's first key is on line 15.
std::string cell_with(const std::string& type, const std::vector<std::string>& lines) {
  std::string joint = "  type: " + type + "\n";
  if (!lines.empty()) {
    joint += "  template:\n";
    for (const auto& l : lines) joint += "    " + l + "\n";
  }
  return replaced(kMinimalCell, "  type: v_groove\n", joint);
}

std::vector<std::string> errors_of(const std::string& text) {
  const cfg::LoadResult r = cfg::parse_cell_config(text, "t.yaml");
  std::vector<std::string> out;
  for (const auto& e : r.errors) out.push_back(e.to_string());
  EXPECT_EQ(r.ok(), out.empty());
  return out;
}

cfg::CellConfig loaded(const std::string& text) {
  const cfg::LoadResult r = cfg::parse_cell_config(text, "t.yaml");
  std::vector<std::string> errs;
  for (const auto& e : r.errors) errs.push_back(e.to_string());
  EXPECT_TRUE(r.ok()) << joined(errs);
  return r.config.value_or(cfg::CellConfig{});
}

void expect_single_error(const std::string& text, const std::string& prefix, const std::string& part) {
  const auto errs = errors_of(text);
  ASSERT_EQ(errs.size(), 1u) << joined(errs);
  EXPECT_THAT(errs[0], StartsWith(prefix));
  EXPECT_THAT(errs[0], HasSubstr(part));
}

// ---- defaults ----

TEST(ConfigJointTemplate, AbsentTemplateGivesTheExtractorsDefaults) {
  for (const char* type : {"v_groove", "fillet", "lap", "butt"}) {
    SCOPED_TRACE(type);
    const cfg::CellConfig c = loaded(cell_with(type, {}));
    const ex::FeatureParams d;  // the extractor's defaults
    const ex::FeatureParams f = seamtrack::runtime::extractor_params(c).features;
    EXPECT_EQ(c.joint.tmpl.deeper, cfg::DeeperDirection::automatic);
    EXPECT_EQ(f.deeper, d.deeper);
    EXPECT_FLOAT_EQ(f.min_angle_between_lines_deg, d.min_angle_between_lines_deg);
    EXPECT_FLOAT_EQ(f.min_score_margin, d.min_score_margin);
    EXPECT_FLOAT_EQ(f.fillet_min_leg_px, d.fillet_min_leg_px);
    EXPECT_FLOAT_EQ(f.fillet_max_angle_deg, d.fillet_max_angle_deg);
    EXPECT_FLOAT_EQ(f.fillet_max_step_px, d.fillet_max_step_px);
    EXPECT_FLOAT_EQ(f.fillet_max_round_px, d.fillet_max_round_px);
    EXPECT_FLOAT_EQ(f.butt_gap_px, d.butt_gap_px);
    EXPECT_FLOAT_EQ(f.butt_min_gap_px, d.butt_min_gap_px);
    EXPECT_FLOAT_EQ(f.butt_max_gap_px, d.butt_max_gap_px);
    EXPECT_FLOAT_EQ(f.butt_max_hilo_px, d.butt_max_hilo_px);
    EXPECT_FLOAT_EQ(f.lap_min_step_px, d.lap_min_step_px);
    EXPECT_FLOAT_EQ(f.lap_max_angle_deg, d.lap_max_angle_deg);
    // The one exception: the cell runs with the laser plane ahead of the torch (8 deg, as
    // extractor_params() did before the key existed; the extractor's own is 3).
    EXPECT_FLOAT_EQ(f.max_bevel_asymmetry_deg, 8.0f);
    // What the template does not set stays the extractor's.
    EXPECT_FLOAT_EQ(f.fillet_full_angle_deg, d.fillet_full_angle_deg);
    EXPECT_FLOAT_EQ(f.butt_min_step_px, d.butt_min_step_px);
    EXPECT_FLOAT_EQ(f.bevel_distance_px, d.bevel_distance_px);
  }
}

TEST(ConfigJointTemplate, DocumentedDefaultsAreTheExtractors) {
  const ex::FeatureParams d;
  auto def = [](const char* key) {
    const cfg::KeyDoc* k = cfg::find_key(std::string("joint.template.") + key);
    EXPECT_NE(k, nullptr) << key;
    return k ? std::stod(k->default_value) : -1.0;
  };
  EXPECT_DOUBLE_EQ(def("min_angle_deg"), static_cast<double>(d.min_angle_between_lines_deg));
  EXPECT_FLOAT_EQ(static_cast<float>(def("min_score_margin")), d.min_score_margin);
  EXPECT_DOUBLE_EQ(def("fillet_min_leg_px"), static_cast<double>(d.fillet_min_leg_px));
  EXPECT_DOUBLE_EQ(def("fillet_max_angle_deg"), static_cast<double>(d.fillet_max_angle_deg));
  EXPECT_DOUBLE_EQ(def("fillet_max_step_px"), static_cast<double>(d.fillet_max_step_px));
  EXPECT_DOUBLE_EQ(def("fillet_max_round_px"), static_cast<double>(d.fillet_max_round_px));
  EXPECT_DOUBLE_EQ(def("butt_gap_px"), static_cast<double>(d.butt_gap_px));
  EXPECT_DOUBLE_EQ(def("butt_min_gap_px"), static_cast<double>(d.butt_min_gap_px));
  EXPECT_DOUBLE_EQ(def("butt_max_gap_px"), static_cast<double>(d.butt_max_gap_px));
  EXPECT_DOUBLE_EQ(def("butt_max_hilo_px"), static_cast<double>(d.butt_max_hilo_px));
  EXPECT_DOUBLE_EQ(def("lap_min_step_px"), static_cast<double>(d.lap_min_step_px));
  EXPECT_DOUBLE_EQ(def("lap_max_angle_deg"), static_cast<double>(d.lap_max_angle_deg));
  EXPECT_DOUBLE_EQ(def("v_groove_max_bevel_asymmetry_deg"), 8.0);
  const cfg::KeyDoc* deeper = cfg::find_key("joint.template.deeper");
  ASSERT_NE(deeper, nullptr);
  EXPECT_EQ(deeper->default_value, "auto");
  EXPECT_THAT(deeper->choices, ::testing::ElementsAre("auto", "down", "up"));
}

// ---- valid values ----

TEST(ConfigJointTemplate, FilletKeysMapIntoFeatureParams) {
  const cfg::CellConfig c = loaded(cell_with(
      "fillet", {"deeper: up", "min_angle_deg: 20", "min_score_margin: 0.2", "fillet_min_leg_px: 150",
                 "fillet_max_angle_deg: 60", "fillet_max_step_px: 12", "fillet_max_round_px: 30"}));
  EXPECT_EQ(c.joint.tmpl.deeper, cfg::DeeperDirection::up);
  EXPECT_NEAR(c.joint.tmpl.min_angle_rad, 20 * kDeg, 1e-12);  // internal units: radians
  EXPECT_NEAR(c.joint.tmpl.fillet_max_angle_rad, 60 * kDeg, 1e-12);
  const ex::FeatureParams f = seamtrack::runtime::extractor_params(c).features;
  EXPECT_EQ(f.deeper, -1);
  EXPECT_FLOAT_EQ(f.min_angle_between_lines_deg, 20.0f);
  EXPECT_FLOAT_EQ(f.min_score_margin, 0.2f);
  EXPECT_FLOAT_EQ(f.fillet_min_leg_px, 150.0f);
  EXPECT_FLOAT_EQ(f.fillet_max_angle_deg, 60.0f);
  EXPECT_FLOAT_EQ(f.fillet_max_step_px, 12.0f);
  EXPECT_FLOAT_EQ(f.fillet_max_round_px, 30.0f);
  // deeper: down is the reference mounting (+v), auto leaves it to the sensor model.
  EXPECT_EQ(seamtrack::runtime::extractor_params(loaded(cell_with("fillet", {"deeper: down"}))).features.deeper, 1);
  EXPECT_EQ(seamtrack::runtime::extractor_params(loaded(cell_with("fillet", {"deeper: auto"}))).features.deeper, 0);
}

TEST(ConfigJointTemplate, ButtLapAndVGrooveKeysMapIntoFeatureParams) {
  const ex::FeatureParams b = seamtrack::runtime::extractor_params(
                                  loaded(cell_with("butt", {"deeper: down", "min_score_margin: 0", "butt_gap_px: 10",
                                                            "butt_min_gap_px: 5", "butt_max_gap_px: 16",
                                                            "butt_max_hilo_px: 4"})))
                                  .features;
  EXPECT_EQ(b.deeper, 1);
  EXPECT_FLOAT_EQ(b.min_score_margin, 0.0f);
  EXPECT_FLOAT_EQ(b.butt_gap_px, 10.0f);
  EXPECT_FLOAT_EQ(b.butt_min_gap_px, 5.0f);
  EXPECT_FLOAT_EQ(b.butt_max_gap_px, 16.0f);
  EXPECT_FLOAT_EQ(b.butt_max_hilo_px, 4.0f);

  const ex::FeatureParams l = seamtrack::runtime::extractor_params(
                                  loaded(cell_with("lap", {"lap_min_step_px: 8", "lap_max_angle_deg: 2.5"})))
                                  .features;
  EXPECT_FLOAT_EQ(l.lap_min_step_px, 8.0f);
  EXPECT_FLOAT_EQ(l.lap_max_angle_deg, 2.5f);

  const ex::FeatureParams v = seamtrack::runtime::extractor_params(
                                  loaded(cell_with("v_groove", {"min_angle_deg: 12", "v_groove_max_bevel_asymmetry_deg: 0"})))
                                  .features;
  EXPECT_FLOAT_EQ(v.min_angle_between_lines_deg, 12.0f);
  EXPECT_FLOAT_EQ(v.max_bevel_asymmetry_deg, 0.0f);  // 0: no check
  // The range's ends are accepted.
  EXPECT_TRUE(errors_of(cell_with("fillet", {"fillet_min_leg_px: 10", "fillet_max_step_px: 0",
                                             "fillet_max_round_px: 5000", "min_angle_deg: 1"}))
                  .empty());
  EXPECT_TRUE(errors_of(cell_with("v_groove", {"v_groove_max_bevel_asymmetry_deg: 45", "min_angle_deg: 45"})).empty());
  // An empty template mapping: the defaults.
  EXPECT_TRUE(errors_of(replaced(kMinimalCell, "  type: v_groove\n", "  type: lap\n  template: {}\n")).empty());
}

TEST(ConfigJointTemplate, TheKeysOfTheOtherJointTypesStayAtTheirDefaults) {
  const ex::FeatureParams d;
  const ex::FeatureParams f =
      seamtrack::runtime::extractor_params(loaded(cell_with("lap", {"lap_min_step_px: 8"}))).features;
  EXPECT_FLOAT_EQ(f.fillet_min_leg_px, d.fillet_min_leg_px);
  EXPECT_FLOAT_EQ(f.butt_max_gap_px, d.butt_max_gap_px);
}

// ---- errors ----

TEST(ConfigJointTemplate, WrongTypeIsAnErrorAtTheKey) {
  expect_single_error(cell_with("fillet", {"fillet_min_leg_px: long"}), "t.yaml:15: joint.template.fillet_min_leg_px: ",
                      "expected a number");
  expect_single_error(cell_with("butt", {"butt_gap_px: [10, 12]"}), "t.yaml:15: joint.template.butt_gap_px: ",
                      "got a list");
  expect_single_error(cell_with("fillet", {"deeper: sideways"}), "t.yaml:15: joint.template.deeper: ",
                      "unknown deeper direction 'sideways' (expected one of: auto, down, up)");
  expect_single_error(cell_with("fillet", {"deeper: 1"}), "t.yaml:15: joint.template.deeper: ", "expected one of: auto, down, up");
  // The template itself must be a mapping.
  expect_single_error(replaced(kMinimalCell, "  type: v_groove\n", "  type: fillet\n  template: 80\n"),
                      "t.yaml:14: joint.template: ", "expected a mapping");
}

TEST(ConfigJointTemplate, OutOfRangeIsAnErrorWithTheRange) {
  expect_single_error(cell_with("fillet", {"fillet_min_leg_px: 5"}), "t.yaml:15: joint.template.fillet_min_leg_px: ",
                      "5 is out of range (expected 10 … 5000)");
  expect_single_error(cell_with("fillet", {"fillet_max_angle_deg: 180"}),
                      "t.yaml:15: joint.template.fillet_max_angle_deg: ", "180 is out of range (expected 10 … 179)");
  expect_single_error(cell_with("fillet", {"min_score_margin: 1.5"}), "t.yaml:15: joint.template.min_score_margin: ",
                      "1.5 is out of range (expected 0 … 1)");
  expect_single_error(cell_with("butt", {"butt_max_hilo_px: 2"}), "t.yaml:15: joint.template.butt_max_hilo_px: ",
                      "2 is out of range (expected 3 … 500)");
  expect_single_error(cell_with("lap", {"lap_max_angle_deg: 0"}), "t.yaml:15: joint.template.lap_max_angle_deg: ",
                      "0 is out of range (expected 0.5 … 45)");
  expect_single_error(cell_with("v_groove", {"v_groove_max_bevel_asymmetry_deg: -1"}),
                      "t.yaml:15: joint.template.v_groove_max_bevel_asymmetry_deg: ", "-1 is out of range (expected 0 … 45)");
  expect_single_error(cell_with("v_groove", {"min_angle_deg: 0.5"}), "t.yaml:15: joint.template.min_angle_deg: ",
                      "0.5 is out of range (expected 1 … 45)");
}

TEST(ConfigJointTemplate, UnknownKeySuggestsTheClosestOne) {
  expect_single_error(cell_with("fillet", {"fillet_min_leg: 80"}), "t.yaml:15: joint.template.fillet_min_leg: ",
                      "did you mean 'fillet_min_leg_px'?");
}

TEST(ConfigJointTemplate, KeyOfAnotherJointTypeDoesNotApply) {
  expect_single_error(cell_with("lap", {"fillet_min_leg_px: 80"}), "t.yaml:15: joint.template.fillet_min_leg_px: ",
                      "does not apply to joint type 'lap' (expected it only with fillet)");
  expect_single_error(cell_with("fillet", {"lap_min_step_px: 5"}), "t.yaml:15: joint.template.lap_min_step_px: ",
                      "does not apply to joint type 'fillet' (expected it only with lap)");
  expect_single_error(cell_with("v_groove", {"butt_gap_px: 10"}), "t.yaml:15: joint.template.butt_gap_px: ",
                      "does not apply to joint type 'v_groove' (expected it only with butt)");
  expect_single_error(cell_with("butt", {"v_groove_max_bevel_asymmetry_deg: 5"}),
                      "t.yaml:15: joint.template.v_groove_max_bevel_asymmetry_deg: ",
                      "does not apply to joint type 'butt' (expected it only with v_groove)");
  expect_single_error(cell_with("lap", {"min_angle_deg: 10"}), "t.yaml:15: joint.template.min_angle_deg: ",
                      "does not apply to joint type 'lap' (expected it only with v_groove or fillet)");
  expect_single_error(cell_with("v_groove", {"deeper: down"}), "t.yaml:15: joint.template.deeper: ",
                      "does not apply to joint type 'v_groove' (expected it only with fillet or butt)");
  expect_single_error(cell_with("lap", {"min_score_margin: 0.2"}), "t.yaml:15: joint.template.min_score_margin: ",
                      "does not apply to joint type 'lap' (expected it only with fillet or butt)");
  // Every such key is reported, each at its own line.
  const auto errs = errors_of(cell_with("butt", {"fillet_max_step_px: 10", "lap_max_angle_deg: 3"}));
  ASSERT_EQ(errs.size(), 2u) << joined(errs);
  EXPECT_THAT(errs[0], StartsWith("t.yaml:15: joint.template.fillet_max_step_px: does not apply"));
  EXPECT_THAT(errs[1], StartsWith("t.yaml:16: joint.template.lap_max_angle_deg: does not apply"));
  // Out of range and not applying: both said.
  const auto both = errors_of(cell_with("lap", {"fillet_min_leg_px: 1"}));
  ASSERT_EQ(both.size(), 2u) << joined(both);
  EXPECT_THAT(joined(both), HasSubstr("out of range"));
  EXPECT_THAT(joined(both), HasSubstr("does not apply"));
}

TEST(ConfigJointTemplate, ChecksAcrossKeys) {
  expect_single_error(cell_with("fillet", {"min_angle_deg: 30", "fillet_max_angle_deg: 25"}),
                      "t.yaml:16: joint.template.fillet_max_angle_deg: ",
                      "fillet_max_angle_deg = 25 deg is not above min_angle_deg = 30 deg (expected max > min)");
  // Against the other key's default: reported at the key given.
  expect_single_error(cell_with("fillet", {"fillet_max_angle_deg: 10", "min_angle_deg: 10"}),
                      "t.yaml:15: joint.template.fillet_max_angle_deg: ", "is not above min_angle_deg");
  expect_single_error(cell_with("butt", {"butt_min_gap_px: 20", "butt_max_gap_px: 10"}),
                      "t.yaml:16: joint.template.butt_max_gap_px: ",
                      "butt_max_gap_px = 10 px is below butt_min_gap_px = 20 px (expected max >= min)");
  expect_single_error(cell_with("butt", {"butt_min_gap_px: 80"}), "t.yaml:15: joint.template.butt_min_gap_px: ",
                      "butt_max_gap_px = 60 px is below butt_min_gap_px = 80 px");
  expect_single_error(cell_with("butt", {"butt_gap_px: 70"}), "t.yaml:15: joint.template.butt_gap_px: ",
                      "70 px is outside the gaps the model accepts (expected 0 (unknown) or butt_min_gap_px … "
                      "butt_max_gap_px = 3 … 60)");
  EXPECT_TRUE(errors_of(cell_with("butt", {"butt_gap_px: 0", "butt_min_gap_px: 20", "butt_max_gap_px: 30"})).empty());
}

// docs/config.md's example of a joint section with a template loads.
TEST(ConfigJointTemplate, DocsExampleLoads) {
  std::ifstream in(std::string(SEAMTRACK_SOURCE_DIR) + "/docs/config.md");
  ASSERT_TRUE(in.good());
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string docs = ss.str();
  const auto start = docs.find("```yaml\njoint:\n");
  ASSERT_NE(start, std::string::npos) << "no joint: example in docs/config.md";
  const auto body = start + 8;
  const auto end = docs.find("```", body);
  ASSERT_NE(end, std::string::npos);
  const std::string joint = docs.substr(body, end - body);
  const std::string text = replaced(kMinimalCell, "joint:\n  type: v_groove\n", joint);
  const cfg::CellConfig c = loaded(text);
  EXPECT_EQ(c.joint.type, cfg::JointType::fillet);
  EXPECT_EQ(c.joint.tmpl.deeper, cfg::DeeperDirection::down);
}

}  // namespace
