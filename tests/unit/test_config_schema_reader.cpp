// The schema-driven reader on its own, with a small file kind declared here: lists of
// mappings and of 3-vectors, element paths in errors, the loader/schema consistency checks,
// and read_document()'s file-level handling.
#include "seamtrack/config/schema_reader.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

namespace {

namespace cfg = seamtrack::config;
using ::testing::ElementsAre;
using ::testing::IsEmpty;

const cfg::Schema& widget_schema() {
  static const cfg::Schema schema = [] {
    cfg::SchemaBuilder t;
    t.str("name", "Name of the widget.").required();
    t.number("length_mm", "mm", 1, 100, "Length.").def("10");
    t.number("turn_deg", "deg", -90, 90, "Turn.").def("0");
    t.map("parts", "The parts.").sequence(1).required();
    t.integer("parts[].id", "", 1, 99, "Part number.").required();
    t.choice("parts[].colour", {"red", "green"}, "Colour.").def("red").noun("part colour");
    t.map("parts[].where", "Where it goes.").def_note("defaults");
    t.vec3("parts[].where.at_mm", "mm", -10, 10, "Position.").def("[0, 0, 0]");
    t.vec3("path_mm", "mm", -1000, 1000, "Path.").sequence(3).def_note("none");
    return std::move(t).build("widget list");
  }();
  return schema;
}

struct Part {
  int id = 0;
  std::string colour;
  seamtrack::Vec3 at = seamtrack::Vec3::Zero();
};

struct Widget {
  std::string name;
  double length_mm = 0, turn_rad = 0;
  std::vector<Part> parts;
  std::vector<seamtrack::Vec3> path;
};

std::vector<std::string> read_widget(const std::string& text, Widget* out = nullptr) {
  Widget w;
  const auto errors = cfg::read_document(widget_schema(), text, "w.yaml", [&](cfg::MapReader& r) {
    if (auto v = r.text("name")) w.name = *v;
    if (auto v = r.number("length_mm")) w.length_mm = *v;
    if (auto v = r.number("turn_deg")) w.turn_rad = *v;
    for (cfg::MapReader& p : r.mappings("parts")) {
      Part part;
      if (auto v = p.integer("id")) part.id = *v;
      if (auto v = p.choice("colour")) part.colour = *v;
      if (auto where = p.mapping("where")) {
        if (auto v = where->vec3("at_mm")) part.at = *v;
        where->finish();
      }
      p.finish();
      w.parts.push_back(part);
    }
    if (auto v = r.vec3_list("path_mm")) w.path = *v;
  });
  if (out) *out = w;
  std::vector<std::string> s;
  for (const auto& e : errors) s.push_back(e.to_string());
  return s;
}

const std::string kWidget =
    "name: w1\n"
    "turn_deg: 90\n"
    "parts:\n"
    "  - {id: 1}\n"
    "  - id: 2\n"
    "    colour: green\n"
    "    where: {at_mm: [1, 2, 3]}\n"
    "path_mm:\n"
    "  - [0, 0, 0]\n"
    "  - [1, 0, 0]\n"
    "  - [2, 0, 0]\n";

TEST(ConfigSchemaReader, ReadsListsOfMappingsAndOfVectors) {
  Widget w;
  EXPECT_THAT(read_widget(kWidget, &w), IsEmpty());
  EXPECT_EQ(w.name, "w1");
  EXPECT_DOUBLE_EQ(w.length_mm, 10);
  EXPECT_NEAR(w.turn_rad, 3.14159265358979323846 / 2, 1e-12);
  ASSERT_EQ(w.parts.size(), 2u);
  EXPECT_EQ(w.parts[0].colour, "red");
  EXPECT_EQ(w.parts[1].colour, "green");
  EXPECT_EQ(w.parts[1].at, seamtrack::Vec3(1, 2, 3));
  ASSERT_EQ(w.path.size(), 3u);
  EXPECT_EQ(w.path[2], seamtrack::Vec3(2, 0, 0));
}

TEST(ConfigSchemaReader, ErrorsNameTheListElement) {
  std::string t = kWidget;
  t.replace(t.find("{id: 1}"), 7, "{id: 1, colour: blue, size: 3}");
  t.replace(t.find("at_mm: [1, 2, 3]"), 16, "at_mm: [1, 2, 30]");
  t.replace(t.find("  - [1, 0, 0]"), 13, "  - [1, 0]");
  EXPECT_THAT(read_widget(t),
              ElementsAre("w.yaml:4: parts[0].colour: unknown part colour 'blue' (expected one of: "
                          "red, green)",
                          "w.yaml:4: parts[0].size: unknown key (expected one of: id, colour, "
                          "where)",
                          "w.yaml:7: parts[1].where.at_mm[2]: 30 is out of range (expected -10 … "
                          "10)",
                          "w.yaml:10: path_mm[1]: has 2 elements (expected a list of 3 numbers in "
                          "mm, -1000 … 1000)"));
}

TEST(ConfigSchemaReader, ListLengthsAndShapes) {
  EXPECT_THAT(read_widget("name: w\nparts: []\n"),
              ElementsAre("w.yaml:2: parts: has 0 elements (expected a list of at least 1 "
                          "mappings)"));
  EXPECT_THAT(read_widget("name: w\n"),
              ElementsAre("w.yaml: parts: missing required key (expected a list of at least 1 "
                          "mappings)"));
  EXPECT_THAT(read_widget("name: w\nparts: [{id: 1}, 7]\npath_mm: [[0, 0, 0], [1, 1, 1]]\n"),
              ElementsAre("w.yaml:2: parts[1]: expected a mapping, got '7'",
                          "w.yaml:3: path_mm: has 2 elements (expected a list of at least 3 lists "
                          "of 3 numbers in mm, -1000 … 1000)"));
  EXPECT_THAT(read_widget("name: w\nparts: [{id: 1}]\npath_mm: [[0, 0, 0], [1, 1, 1], [a, 1, 1]]\n"),
              ElementsAre("w.yaml:3: path_mm[2]: expected a number for x, got 'a'"));
}

TEST(ConfigSchemaReader, LoaderAndSchemaMustAgree) {
  const auto errors = cfg::read_document(widget_schema(), "name: w\nparts: [{id: 1}]\n", "w.yaml",
                                         [&](cfg::MapReader& r) {
                                           (void)r.text("name");
                                           (void)r.number("nope");        // not documented
                                           (void)r.mapping("parts");      // a list, read as one
                                           (void)r.vec3("path_mm");       // a list, read as one
                                         });
  std::vector<std::string> s;
  for (const auto& e : errors) s.push_back(e.to_string());
  EXPECT_THAT(s, ElementsAre(
                     "w.yaml: nope: internal error: the loader reads a key that is not documented",
                     "w.yaml: parts: internal error: the loader reads the key as one value, "
                     "documented as a list",
                     "w.yaml: path_mm: internal error: the loader reads the key as one value, "
                     "documented as a list",
                     "w.yaml: length_mm: internal error: documented key is never read by the "
                     "loader",
                     "w.yaml: turn_deg: internal error: documented key is never read by the "
                     "loader"));
}

TEST(ConfigSchemaReader, ReadDocumentNeverThrows) {
  const auto errors = cfg::read_document(widget_schema(), kWidget, "w.yaml", [](cfg::MapReader&) {
    throw std::runtime_error("boom");
  });
  ASSERT_FALSE(errors.empty());
  EXPECT_EQ(errors.back().to_string(), "w.yaml: internal error: boom");
  // Leading ',' (yaml-cpp 0.7's LoadAll loops forever on it) and other file-level problems.
  EXPECT_THAT(read_widget(","), ::testing::Not(IsEmpty()));
  EXPECT_THAT(read_widget(""), ElementsAre("w.yaml: the file is empty (expected a mapping with the "
                                           "sections name, parts)"));
  EXPECT_THAT(read_widget("~\n"), ElementsAre("w.yaml:1: no list could be read from here (expected "
                                              "a mapping with the sections name, parts)"));
}

TEST(ConfigSchemaReader, SchemaIndex) {
  const cfg::Schema& s = widget_schema();
  EXPECT_THAT(s.problems(), IsEmpty());
  EXPECT_THAT(s.children_of(""), ElementsAre("name", "length_mm", "turn_deg", "parts", "path_mm"));
  EXPECT_THAT(s.children_of("parts[]"), ElementsAre("id", "colour", "where"));
  EXPECT_THAT(s.children_of("parts[].where"), ElementsAre("at_mm"));
  ASSERT_NE(s.find("parts[].where.at_mm"), nullptr);
  EXPECT_EQ(s.find("parts.id"), nullptr);
  EXPECT_EQ(s.type_name(*s.find("path_mm")), "list of [3 numbers]");

  cfg::SchemaBuilder bad;
  bad.number("a.b", "", 0, 1, "Orphan.");
  bad.map("l", "List.").sequence();
  bad.number("l.x", "", 0, 1, "Under a list, not its elements.");
  bad.str("c", "Required with a default.").required().def("x");
  const cfg::Schema b = std::move(bad).build("bad");
  EXPECT_THAT(b.problems(),
              ElementsAre("a.b: its parent is not declared",
                          "l.x: its parent is a list: declare it under 'l[]'",
                          "c: required key with a default"));
}

}  // namespace
