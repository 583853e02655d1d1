#pragma once
// Schema-driven reading of a YAML file, shared by every file kind (the cell configuration,
// the simulator's scenarios, ...).
//
// A file kind declares its keys once, in a Schema (SchemaBuilder below): type, unit, range,
// default, description. Its loader then reads every key through a MapReader, which looks the
// key up in that schema, converts the value to internal units (ms, us -> s; deg -> rad),
// records which keys of each mapping it consumed and, at finish(), reports the keys it did
// not consume as unknown (with a suggestion). So a loader accepts exactly the documented
// keys, and a documented key its loader never reads is reported as an internal error.
//
// Every problem goes to a Context as a ConfigError "file:line: key.path: what is wrong
// (expected ...)"; reading goes on after an error, so all errors of a file are reported at
// once. read_document() does the file-level part for every kind: YAML syntax errors with
// their line, at most one document (without YAML::LoadAll, which loops forever on some
// invalid input in yaml-cpp 0.7), an empty file, a top level that is not a mapping, and it
// never throws.
//
// No yaml-cpp type appears here: the YAML nodes live behind MapReader's implementation.
//
// Declaring keys
// --------------
// Paths are dotted: "workpiece.seam.points_mm". A key's parent must be declared as a
// mapping (map()) or as a list of mappings (see below). Scalars:
//
//   SchemaBuilder t;
//   t.map("robot", "Where the torch starts.").def_note("defaults");
//   t.number("robot.start_s_mm", "mm", 0, 100000, "Arc length where the torch starts.").def("0");
//   t.choice("workpiece.joint", {"v_groove", "fillet"}, "Joint geometry.").required()
//       .noun("joint type");   // "unknown joint type 'x' (expected one of: ...)"
//
// Keys of "sequence" type (a YAML list) are declared with sequence(min_items):
//
//   - a list of mappings: map(path).sequence(). Each element is a mapping whose keys are
//     declared under "path[]", e.g. "faults[].at_s", "faults[].type". MapReader::mappings()
//     returns one reader per element; errors name the element: "faults[1].type".
//   - a list of 3-vectors: vec3(path, ...).sequence(2) (at least 2 elements), read with
//     MapReader::vec3_list(); the range applies to every number; errors name the element:
//     "workpiece.seam.points_mm[1]".
//
//   t.map("faults", "Scripted faults.").sequence().def_note("none");
//   t.number("faults[].at_s", "s", 0, 86400, "When the fault starts.").required();
//   t.vec3("workpiece.seam.points_mm", "mm", -10000, 10000, "Seam points.").sequence(2).required();
#include "seamtrack/config/cell_config.hpp"  // ConfigError, KeyDoc, KeyType
#include "seamtrack/core/pose.hpp"

#include <array>
#include <cstddef>
#include <functional>
#include <initializer_list>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <unordered_map>
#include <unordered_set>
#include <vector>

namespace seamtrack::config {

// ---------------------------------------------------------------------------------------
// Text helpers shared by loaders (for consistent messages).

std::string format_number(double v);  // "%.15g": 0.1 -> "0.1", 1e6 -> "1000000"
std::string format_short(double v);   // "%.4g": 33.333333 -> "33.33"
/// 'text' (cut after 60 characters). (Not named "quoted": std::quoted would win through
/// argument-dependent lookup for std::string arguments.)
std::string quote(std::string_view s);
std::string join_list(const std::vector<std::string>& items);  // "a, b, c"
/// "[400, -100, 200]" with format_short.
std::string format_vec3(const Vec3& v);

// ---------------------------------------------------------------------------------------
// Schema: the documented keys of one file kind.

class Schema {
 public:
  /// What the files are, for messages: "cell configuration", "scenario".
  const std::string& file_kind() const { return file_kind_; }
  /// Every key, parents before their children, in declaration order.
  const std::vector<KeyDoc>& keys() const { return keys_; }
  /// The key by its full schema path ("faults[].type" for a key of each list element);
  /// nullptr if there is none.
  const KeyDoc* find(std::string_view path) const;
  /// Leaf names documented directly in a mapping: "" is the top level, "faults[]" each
  /// element of the list of mappings "faults".
  const std::vector<std::string>& children_of(std::string_view mapping_path) const;
  /// Declared with sequence(): a YAML list of mappings (type mapping) or of 3-vectors.
  bool is_sequence(const KeyDoc& k) const;
  /// Fewest elements a sequence key takes.
  std::size_t min_items(const KeyDoc& k) const;
  /// The noun of a choice key in "unknown <noun> 'x'" ("joint type", "fault type").
  std::string choice_noun(const KeyDoc& k) const;
  /// KeyDoc::type_name(), or "list of mappings" / "list of [3 numbers]" for sequences.
  std::string type_name(const KeyDoc& k) const;
  /// What the top level of a file must be, for the empty-file and wrong-top-level messages:
  /// "a mapping with the sections cell, camera, ..." unless the schema sets its own.
  const std::string& top_level_expectation() const { return top_level_; }
  /// What a value of the key must be: "an integer in px, 16 … 16384", "one of: a, b".
  std::string expectation(const KeyDoc& k) const;
  /// Problems of the table itself (a parent that is not a mapping, a choice without
  /// values, a required key with a default, ...); empty when it is sound.
  std::vector<std::string> problems() const;

 private:
  friend class SchemaBuilder;
  struct Extra {
    bool sequence = false;
    std::size_t min_items = 0;
    std::string noun;
  };
  struct Hash {
    using is_transparent = void;
    std::size_t operator()(std::string_view s) const noexcept {
      return std::hash<std::string_view>{}(s);
    }
  };
  using Index = std::unordered_map<std::string, std::size_t, Hash, std::equal_to<>>;
  std::size_t index_of(const KeyDoc& k) const {
    return static_cast<std::size_t>(&k - keys_.data());
  }

  std::string file_kind_;
  std::string top_level_;
  std::vector<KeyDoc> keys_;
  std::vector<Extra> extra_;  // parallel to keys_
  Index by_path_;
  std::unordered_map<std::string, std::vector<std::string>, Hash, std::equal_to<>> children_;
};

class SchemaBuilder;

/// Fills one key of a SchemaBuilder (fluent). Valid until the next key is added.
class KeyBuilder {
 public:
  KeyBuilder& required();
  KeyBuilder& required_when(std::string condition);  // "camera.backend is aravis"
  KeyBuilder& def(std::string yaml_text);             // default as YAML: "30", "[0, 0, 1]", "\"\""
  KeyBuilder& def_note(std::string text);             // shown instead of the default
  KeyBuilder& range(double lo, double hi);            // inclusive
  KeyBuilder& range_note(std::string text);           // "0 (auto) or 576 … 16384"
  KeyBuilder& unit(std::string unit);
  KeyBuilder& choices(std::vector<std::string> values);
  KeyBuilder& noun(std::string noun);                 // of a choice: "fault type"
  /// The key is a YAML list (see the top of this file): of mappings for a map() key, of
  /// 3-vectors for a vec3() key; with at least min_items elements.
  KeyBuilder& sequence(std::size_t min_items = 0);

 private:
  friend class SchemaBuilder;
  KeyBuilder(SchemaBuilder& b, std::size_t i) : b_(&b), i_(i) {}
  KeyDoc& doc();
  SchemaBuilder* b_;
  std::size_t i_;
};

class SchemaBuilder {
 public:
  KeyBuilder add(std::string path, KeyType type, std::string description);
  KeyBuilder map(std::string path, std::string description);
  KeyBuilder str(std::string path, std::string description);
  KeyBuilder path(std::string path, std::string description);  // absolute
  KeyBuilder host(std::string path, std::string description);
  KeyBuilder boolean(std::string path, std::string description);
  KeyBuilder integer(std::string path, std::string unit, double lo, double hi,
                     std::string description);
  KeyBuilder number(std::string path, std::string unit, double lo, double hi,
                    std::string description);
  KeyBuilder unbounded(std::string path, std::string unit, std::string description);  // finite
  KeyBuilder vec3(std::string path, std::string unit, double lo, double hi,
                  std::string description);
  KeyBuilder vec3(std::string path, std::string unit, std::string description);  // finite
  KeyBuilder choice(std::string path, std::vector<std::string> values, std::string description);
  /// Replaces the generated "a mapping with the sections ..." of the file-level messages.
  void top_level_expectation(std::string text) { top_level_ = std::move(text); }

  Schema build(std::string file_kind) &&;

 private:
  friend class KeyBuilder;
  std::vector<KeyDoc> keys_;
  std::vector<Schema::Extra> extra_;
  std::string top_level_;
};

/// The names of an enumeration's values (its to_string()), e.g. for SchemaBuilder::choice().
template <class E, std::size_t N>
std::vector<std::string> names_of(const std::array<E, N>& values) {
  std::vector<std::string> out;
  out.reserve(N);
  for (E v : values) out.emplace_back(to_string(v));
  return out;
}

/// The cell configuration's schema (documented_keys() is its key list).
const Schema& cell_config_schema();

// ---------------------------------------------------------------------------------------
// Reading.

/// Collects the errors of one file and what the loader learnt about its keys.
class Context {
 public:
  Context(const Schema& schema, std::string file);

  const Schema& schema() const { return *schema_; }
  const std::string& file() const { return file_; }

  void error(int line, std::string key_path, std::string message);
  /// A bug of the loader or its schema (reported, never thrown).
  void internal(std::string key_path, std::string message);

  /// A key whose value (from the file or its default) converted and validated.
  void mark_good(const std::string& path, int line);
  /// A key whose value was read but is wrong (the loader reported it).
  void mark_bad(const std::string& path);
  void record_line(const std::string& path, int line);
  /// Every path was marked good.
  bool good(std::initializer_list<std::string_view> paths) const;
  /// Line of a key given in the file; 0 if it came from a default.
  int line(const std::string& path) const;
  /// Line of the key, else of its nearest enclosing mapping given in the file (for errors
  /// about a defaulted key); 0 if none.
  int line_or_parent(const std::string& path) const;

  std::size_t error_count() const { return errors_.size(); }
  /// The errors, sorted by line (errors without a line last); the context is left empty.
  std::vector<ConfigError> take_errors();

 private:
  const Schema* schema_;
  std::string file_;
  std::vector<ConfigError> errors_;
  std::unordered_set<std::string> good_;
  std::unordered_map<std::string, int> lines_;
};

/// Reads one mapping of the file: typed values by key, defaults from the schema, unknown
/// keys reported at finish(). A read returns nullopt when the key is absent without a
/// default, or when its value is wrong (the error is reported).
class MapReader {
 public:
  MapReader(MapReader&&) noexcept;
  MapReader& operator=(MapReader&&) noexcept;
  MapReader(const MapReader&) = delete;
  MapReader& operator=(const MapReader&) = delete;
  ~MapReader();

  /// The mapping is in the file (false: an absent optional mapping, its defaults apply).
  bool present() const;
  /// Path as errors show it: "camera.sim", "faults[1]" ("" for the top level).
  const std::string& path() const;
  /// Path in the schema: "faults[]" for every element of faults.
  const std::string& schema_path() const;
  /// Line of the mapping's key (of the element for a list element).
  int line() const;
  std::string path(std::string_view key) const;
  /// The key is given in this mapping of the file.
  bool has(std::string_view key) const;
  /// Line of the key if it is in the file, else the mapping's line.
  int line(std::string_view key) const;
  /// Reports an error at the key (its line, or the mapping's) and marks it bad.
  void error(std::string_view key, std::string message);
  /// Reports the key as missing: "missing required key (expected …[, required when …])".
  void missing(std::string_view key);
  /// Path and line of element i of a list key ("points_mm[1]"); the key's line if the
  /// element has none.
  std::string item_path(std::string_view key, std::size_t i) const;
  int item_line(std::string_view key, std::size_t i) const;
  /// Reports an error at element i of a list key and marks the key bad.
  void item_error(std::string_view key, std::size_t i, std::string message);
  Context& context();

  std::optional<double> number(std::string_view key);      // in internal units
  std::optional<int> integer(std::string_view key);
  std::optional<long long> integer64(std::string_view key);  // for ranges beyond int
  std::optional<bool> boolean(std::string_view key);
  /// string, path (absolute) or host.
  std::optional<std::string> text(std::string_view key);
  /// A path key that may also be relative: resolved against base_dir (made absolute) and
  /// normalised. "" when the key is given empty and its default is "".
  std::optional<std::string> file_path(std::string_view key, const std::string& base_dir);
  std::optional<std::string> choice(std::string_view key);
  template <class E, std::size_t N>
  std::optional<E> choice(std::string_view key, const std::array<E, N>& values) {
    const auto s = choice(key);
    if (!s) return std::nullopt;
    for (E v : values)
      if (*s == to_string(v)) return v;
    context().internal(path(key), "documented choice " + quote(*s) + " has no enum value");
    return std::nullopt;
  }
  std::optional<Vec3> vec3(std::string_view key);  // in internal units

  /// A reader for a sub-mapping. Absent (or null) and optional: a reader over an empty
  /// mapping whose present() is false, so the defaults apply. Absent and required, or not a
  /// mapping: the error is reported and nullopt returned.
  std::optional<MapReader> mapping(std::string_view key);
  /// A list of mappings: one reader per element that is a mapping (path "key[i]"); each
  /// must be read and finish()ed. Absent or null: none (missing is reported if required).
  std::vector<MapReader> mappings(std::string_view key);
  /// A list of 3-vectors (in internal units) with at least the schema's min_items elements.
  std::optional<std::vector<Vec3>> vec3_list(std::string_view key);

  /// Reports the keys not consumed as unknown (with a suggestion), and documented keys the
  /// loader never asked for as internal errors. Only the first call does anything.
  void finish();

 private:
  struct Impl;
  friend struct MapReaderAccess;
  explicit MapReader(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

/// Reads a whole file's text with every file-level check, calls read(root) with the reader
/// of its top-level mapping (only when there is one), finishes that reader and returns all
/// errors in line order. Never throws: an exception of read() becomes an internal error.
std::vector<ConfigError> read_document(const Schema& schema, const std::string& yaml_text,
                                       const std::string& file_name,
                                       const std::function<void(MapReader& root)>& read);

/// The bytes of a file (at most 16 MiB), or why it cannot be read:
/// "path: cannot read the file (No such file or directory)".
struct FileText {
  std::string text;
  std::optional<ConfigError> error;  // set: unreadable
};
FileText read_text_file(const std::string& path, const Schema& schema);

/// A loader's file: `parse(text)`, or a Load (with `unreadable` and `errors`) that says why
/// the file cannot be read.
template <class Load, class Parse>
Load load_text_file(const std::string& path, const Schema& schema, Parse&& parse) {
  FileText file = read_text_file(path, schema);
  if (file.error) {
    Load out;
    out.unreadable = true;
    out.errors.push_back(std::move(*file.error));
    return out;
  }
  return parse(file.text);
}

}  // namespace seamtrack::config
