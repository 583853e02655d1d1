// Schema-driven YAML reading shared by every file kind: Schema and its builder, Context,
// MapReader, read_document(), read_text_file(). See schema_reader.hpp.
#include "seamtrack/config/schema_reader.hpp"

#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <set>
#include <sstream>
#include <system_error>
#include <utility>

namespace seamtrack::config {

namespace {

constexpr double kPi = 3.14159265358979323846;

double unit_scale(const std::string& unit) {
  if (unit == "ms") return 1e-3;
  if (unit == "us") return 1e-6;
  if (unit == "deg" || unit == "deg/s") return kPi / 180.0;
  return 1.0;
}

int line_of(const YAML::Node& n) {
  const YAML::Mark m = n.Mark();
  return (m.is_null() || m.line < 0) ? 0 : m.line + 1;
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t subst = prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1);
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, subst});
    }
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

std::string_view leaf_of(std::string_view path) {
  const auto dot = path.rfind('.');
  return dot == std::string_view::npos ? path : path.substr(dot + 1);
}

std::string_view parent_of(std::string_view path) {
  const auto dot = path.rfind('.');
  return dot == std::string_view::npos ? std::string_view{} : path.substr(0, dot);
}

std::string join_path(std::string_view prefix, std::string_view key) {
  if (prefix.empty()) return std::string(key);
  std::string s(prefix);
  s += '.';
  s += key;
  return s;
}

std::string indexed(std::string_view path, std::size_t i) {
  return std::string(path) + "[" + std::to_string(i) + "]";
}

/// "a mapping", "a list", "nothing", "'text'".
std::string describe_node(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Map: return "a mapping";
    case YAML::NodeType::Sequence: return "a list";
    case YAML::NodeType::Scalar: return n.Tag() == "!" ? "the string " + quote(n.Scalar())
                                                        : quote(n.Scalar());
    case YAML::NodeType::Null:
    case YAML::NodeType::Undefined: return "nothing";
  }
  return "?";
}

/// What a single (non-list) value of the key expects.
std::string single_expectation(const KeyDoc& d) {
  std::string s;
  switch (d.type) {
    case KeyType::mapping: return "a mapping";
    case KeyType::string: return "a string";
    case KeyType::path: return "an absolute path";
    case KeyType::host: return "a host name or IP address";
    case KeyType::boolean: return "true or false";
    case KeyType::choice: return "one of: " + join_list(d.choices);
    case KeyType::integer: s = "an integer"; break;
    case KeyType::number: s = "a number"; break;
    case KeyType::vector3: s = "a list of 3 numbers"; break;
  }
  if (!d.unit.empty()) s += " in " + d.unit;
  const std::string range = d.range_text();
  if (!range.empty() && range != "finite") s += ", " + range;
  return s;
}

/// Range text as the out-of-range message shows it: "1 … 1000".
std::string range_expectation(const KeyDoc& d) {
  if (!d.range_note.empty()) return d.range_note;
  if (d.min && d.max) return format_number(*d.min) + " … " + format_number(*d.max);
  return "a finite number";
}

/// "camera backend", "joint type", ...: the parent's and the key's names.
std::string default_noun(std::string_view path) {
  const std::string_view leaf = leaf_of(path);
  std::string_view parent = leaf_of(parent_of(path));
  if (parent.size() >= 2 && parent.substr(parent.size() - 2) == "[]")
    parent.remove_suffix(2);
  std::string noun(parent);
  if (!noun.empty()) noun += ' ';
  for (char c : leaf) noun += (c == '_') ? ' ' : c;
  return noun;
}

/// Parses a YAML number (decimal, exponent, .inf/.nan). nullopt if it is not one.
std::optional<double> parse_double(const std::string& s) {
  const std::string l = lower(s);
  if (l == ".inf" || l == "+.inf") return HUGE_VAL;
  if (l == "-.inf") return -HUGE_VAL;
  if (l == ".nan") return std::nan("");
  std::string_view v(s);
  if (!v.empty() && v.front() == '+') v.remove_prefix(1);
  if (v.empty()) return std::nullopt;
  double out = 0;
  const auto [ptr, ec] = std::from_chars(v.data(), v.data() + v.size(), out);
  if (ec != std::errc() || ptr != v.data() + v.size()) return std::nullopt;
  return out;
}

std::optional<long long> parse_integer(const std::string& s) {
  std::string_view v(s);
  if (!v.empty() && v.front() == '+') v.remove_prefix(1);
  if (v.empty()) return std::nullopt;
  long long out = 0;
  const auto [ptr, ec] = std::from_chars(v.data(), v.data() + v.size(), out);
  if (ec != std::errc() || ptr != v.data() + v.size()) return std::nullopt;
  return out;
}

bool valid_host(const std::string& h) {
  if (h.empty() || h.size() > 253) return false;
  return std::all_of(h.begin(), h.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '.' || c == '-' || c == ':';
  });
}

/// Counts document starts only. (YAML::LoadAll is not used: yaml-cpp 0.7 loops forever,
/// allocating, on some invalid input such as a leading ',' — yaml-cpp issue #1040 / PR #1319.)
class DocumentStarts : public YAML::EventHandler {
 public:
  void OnDocumentStart(const YAML::Mark& mark) override { marks.push_back(mark); }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark&, YAML::anchor_t) override {}
  void OnAlias(const YAML::Mark&, YAML::anchor_t) override {}
  void OnScalar(const YAML::Mark&, const std::string&, YAML::anchor_t, const std::string&) override {}
  void OnSequenceStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                       YAML::EmitterStyle::value) override {}
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                  YAML::EmitterStyle::value) override {}
  void OnMapEnd() override {}
  std::vector<YAML::Mark> marks;
};

/// 1-based line where a second YAML document starts, 0 if there is none. Reads at most two
/// documents. Throws YAML::Exception on a syntax error in the second document.
int second_document(const std::string& text) {
  std::istringstream in(text);
  YAML::Parser parser(in);
  DocumentStarts starts;
  for (int i = 0; i < 2 && parser.HandleNextDocument(starts); ++i) {
  }
  // A parser that is stuck reports the same start again: that is not a second document.
  if (starts.marks.size() < 2 || starts.marks[1].pos <= starts.marks[0].pos) return 0;
  return starts.marks[1].line + 1;
}

/// "configuration" of "cell configuration".
std::string_view last_word(std::string_view s) {
  const auto sp = s.rfind(' ');
  return sp == std::string_view::npos ? s : s.substr(sp + 1);
}

/// 1-based line of the first line that is neither blank nor a comment; 0 if there is none.
int first_content_line(const std::string& text) {
  std::istringstream in(text);
  int n = 0;
  for (std::string l; std::getline(in, l);) {
    ++n;
    const auto first = l.find_first_not_of(" \t\r");
    if (first != std::string::npos && l[first] != '#') return n;
  }
  return 0;
}

}  // namespace

// ---------------------------------------------------------------------------------------
// Text helpers.

std::string format_number(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.15g", v);
  return buf;
}

std::string format_short(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

std::string quote(std::string_view s) {
  std::string t(s.substr(0, 60));
  if (s.size() > 60) t += "…";
  return "'" + t + "'";
}

std::string join_list(const std::vector<std::string>& items) {
  std::string s;
  for (const std::string& i : items) {
    if (!s.empty()) s += ", ";
    s += i;
  }
  return s;
}

std::string format_vec3(const Vec3& v) {
  return "[" + format_short(v.x()) + ", " + format_short(v.y()) + ", " + format_short(v.z()) + "]";
}

// ---------------------------------------------------------------------------------------
// Schema.

const KeyDoc* Schema::find(std::string_view path) const {
  const auto it = by_path_.find(path);
  return it == by_path_.end() ? nullptr : &keys_[it->second];
}

const std::vector<std::string>& Schema::children_of(std::string_view mapping_path) const {
  static const std::vector<std::string> none;
  const auto it = children_.find(mapping_path);
  return it == children_.end() ? none : it->second;
}

bool Schema::is_sequence(const KeyDoc& k) const { return extra_[index_of(k)].sequence; }

std::size_t Schema::min_items(const KeyDoc& k) const { return extra_[index_of(k)].min_items; }

std::string Schema::choice_noun(const KeyDoc& k) const {
  const std::string& n = extra_[index_of(k)].noun;
  return n.empty() ? default_noun(k.path) : n;
}

std::string Schema::type_name(const KeyDoc& k) const {
  if (!is_sequence(k)) return k.type_name();
  if (k.type == KeyType::mapping) return "list of mappings";
  return "list of " + k.type_name();
}

std::string Schema::expectation(const KeyDoc& d) const {
  if (!is_sequence(d)) return single_expectation(d);
  const std::size_t n = min_items(d);
  std::string s = "a list of ";
  if (n > 0) s += "at least " + std::to_string(n) + " ";
  if (d.type == KeyType::mapping) return s + "mappings";
  if (d.type == KeyType::vector3) {
    s += "lists of 3 numbers";
    if (!d.unit.empty()) s += " in " + d.unit;
    const std::string range = d.range_text();
    if (!range.empty() && range != "finite") s += ", " + range;
    return s;
  }
  return s + "values";
}

std::vector<std::string> Schema::problems() const {
  std::vector<std::string> out;
  std::set<std::string> seen;
  for (const KeyDoc& k : keys_) {
    const std::string at = k.path + ": ";
    if (!seen.insert(k.path).second) out.push_back(at + "declared twice");
    if (k.description.empty()) out.push_back(at + "no description");
    if (find(k.path) != &k) out.push_back(at + "not found by its path");
    const std::string_view parent = parent_of(k.path);
    if (!parent.empty()) {
      const bool element = parent.size() > 2 && parent.substr(parent.size() - 2) == "[]";
      const KeyDoc* p = find(element ? parent.substr(0, parent.size() - 2) : parent);
      if (!p)
        out.push_back(at + "its parent is not declared");
      else if (p->type != KeyType::mapping)
        out.push_back(at + "its parent is not a mapping");
      else if (is_sequence(*p) != element)
        out.push_back(at + (element ? "its parent is not a list of mappings"
                                    : "its parent is a list: declare it under '" +
                                          std::string(parent) + "[]'"));
    }
    if (k.type == KeyType::choice && k.choices.empty()) out.push_back(at + "a choice without values");
    if (k.required && !k.default_value.empty()) out.push_back(at + "required key with a default");
    if (is_sequence(k) && k.type != KeyType::mapping && k.type != KeyType::vector3)
      out.push_back(at + "only mappings and 3-vectors can be lists");
    if (!is_sequence(k) && min_items(k) != 0) out.push_back(at + "min_items without a list");
    if (k.default_text().empty()) out.push_back(at + "no default text");
    if (type_name(k).empty()) out.push_back(at + "no type name");
  }
  return out;
}

// ---------------------------------------------------------------------------------------
// SchemaBuilder / KeyBuilder.

KeyDoc& KeyBuilder::doc() { return b_->keys_[i_]; }

KeyBuilder& KeyBuilder::required() {
  doc().required = true;
  return *this;
}
KeyBuilder& KeyBuilder::required_when(std::string condition) {
  doc().required_when = std::move(condition);
  return *this;
}
KeyBuilder& KeyBuilder::def(std::string yaml_text) {
  doc().default_value = std::move(yaml_text);
  return *this;
}
KeyBuilder& KeyBuilder::def_note(std::string text) {
  doc().default_note = std::move(text);
  return *this;
}
KeyBuilder& KeyBuilder::range(double lo, double hi) {
  doc().min = lo;
  doc().max = hi;
  return *this;
}
KeyBuilder& KeyBuilder::range_note(std::string text) {
  doc().range_note = std::move(text);
  return *this;
}
KeyBuilder& KeyBuilder::unit(std::string unit) {
  doc().unit = std::move(unit);
  return *this;
}
KeyBuilder& KeyBuilder::choices(std::vector<std::string> values) {
  doc().choices = std::move(values);
  return *this;
}
KeyBuilder& KeyBuilder::noun(std::string noun) {
  b_->extra_[i_].noun = std::move(noun);
  return *this;
}
KeyBuilder& KeyBuilder::sequence(std::size_t min_items) {
  b_->extra_[i_].sequence = true;
  b_->extra_[i_].min_items = min_items;
  return *this;
}

KeyBuilder SchemaBuilder::add(std::string path, KeyType type, std::string description) {
  KeyDoc& d = keys_.emplace_back();
  extra_.emplace_back();
  d.path = std::move(path);
  d.type = type;
  d.description = std::move(description);
  return KeyBuilder(*this, keys_.size() - 1);
}
KeyBuilder SchemaBuilder::map(std::string path, std::string description) {
  return add(std::move(path), KeyType::mapping, std::move(description));
}
KeyBuilder SchemaBuilder::str(std::string path, std::string description) {
  return add(std::move(path), KeyType::string, std::move(description));
}
KeyBuilder SchemaBuilder::path(std::string path, std::string description) {
  return add(std::move(path), KeyType::path, std::move(description));
}
KeyBuilder SchemaBuilder::host(std::string path, std::string description) {
  return add(std::move(path), KeyType::host, std::move(description));
}
KeyBuilder SchemaBuilder::boolean(std::string path, std::string description) {
  return add(std::move(path), KeyType::boolean, std::move(description));
}
KeyBuilder SchemaBuilder::integer(std::string path, std::string unit, double lo, double hi,
                                  std::string description) {
  auto k = add(std::move(path), KeyType::integer, std::move(description));
  k.unit(std::move(unit)).range(lo, hi);
  return k;
}
KeyBuilder SchemaBuilder::number(std::string path, std::string unit, double lo, double hi,
                                 std::string description) {
  auto k = add(std::move(path), KeyType::number, std::move(description));
  k.unit(std::move(unit)).range(lo, hi);
  return k;
}
KeyBuilder SchemaBuilder::unbounded(std::string path, std::string unit, std::string description) {
  auto k = add(std::move(path), KeyType::number, std::move(description));
  k.unit(std::move(unit));
  return k;
}
KeyBuilder SchemaBuilder::vec3(std::string path, std::string unit, double lo, double hi,
                               std::string description) {
  auto k = add(std::move(path), KeyType::vector3, std::move(description));
  k.unit(std::move(unit)).range(lo, hi);
  return k;
}
KeyBuilder SchemaBuilder::vec3(std::string path, std::string unit, std::string description) {
  auto k = add(std::move(path), KeyType::vector3, std::move(description));
  k.unit(std::move(unit));
  return k;
}
KeyBuilder SchemaBuilder::choice(std::string path, std::vector<std::string> values,
                                 std::string description) {
  auto k = add(std::move(path), KeyType::choice, std::move(description));
  k.choices(std::move(values));
  return k;
}

Schema SchemaBuilder::build(std::string file_kind) && {
  Schema s;
  s.file_kind_ = std::move(file_kind);
  s.keys_ = std::move(keys_);
  s.extra_ = std::move(extra_);
  for (std::size_t i = 0; i < s.keys_.size(); ++i) {
    const std::string& p = s.keys_[i].path;
    s.by_path_.emplace(p, i);
    auto& kids = s.children_[std::string(parent_of(p))];
    kids.emplace_back(leaf_of(p));
  }
  if (top_level_.empty()) {
    std::vector<std::string> req;
    for (const KeyDoc& k : s.keys_)
      if (k.required && k.path.find('.') == std::string::npos) req.push_back(k.path);
    s.top_level_ = "a mapping with the sections " + join_list(req);
  } else {
    s.top_level_ = std::move(top_level_);
  }
  return s;
}

// ---------------------------------------------------------------------------------------
// Context.

Context::Context(const Schema& schema, std::string file)
    : schema_(&schema), file_(std::move(file)) {}

void Context::error(int line, std::string key_path, std::string message) {
  errors_.push_back(ConfigError{file_, line, std::move(key_path), std::move(message)});
}

void Context::internal(std::string key_path, std::string message) {
  error(0, std::move(key_path), "internal error: " + message);
}

void Context::mark_good(const std::string& path, int line) {
  good_.insert(path);
  if (line > 0) lines_[path] = line;
}

void Context::mark_bad(const std::string& path) { good_.erase(path); }

void Context::record_line(const std::string& path, int line) {
  if (line > 0) lines_[path] = line;
}

bool Context::good(std::initializer_list<std::string_view> paths) const {
  return std::all_of(paths.begin(), paths.end(),
                     [&](std::string_view p) { return good_.count(std::string(p)) != 0; });
}

int Context::line(const std::string& path) const {
  const auto it = lines_.find(path);
  return it == lines_.end() ? 0 : it->second;
}

int Context::line_or_parent(const std::string& path) const {
  int l = line(path);
  std::string_view p = path;
  while (l == 0 && !p.empty()) {
    p = parent_of(p);
    l = line(std::string(p));
  }
  return l;
}

std::vector<ConfigError> Context::take_errors() {
  std::stable_sort(errors_.begin(), errors_.end(), [](const ConfigError& a, const ConfigError& b) {
    const int la = a.line == 0 ? std::numeric_limits<int>::max() : a.line;
    const int lb = b.line == 0 ? std::numeric_limits<int>::max() : b.line;
    return la < lb;
  });
  return std::move(errors_);
}

// ---------------------------------------------------------------------------------------
// MapReader.

struct MapReaderAccess {
  static MapReader make(Context& ctx, const YAML::Node& node, std::string path,
                        std::string schema_path, int line, bool present);
};

struct MapReader::Impl {
  struct Entry {
    std::string key;
    YAML::Node key_node;
    YAML::Node value;
    bool used = false;
  };
  struct Source {
    YAML::Node node;
    int line = 0;
  };

  Context* ctx;
  std::string path_;
  std::string schema_path_;
  int line_ = 0;
  bool present_ = false;
  bool finished_ = false;
  std::vector<Entry> entries_;
  std::set<std::string> asked_;

  Impl(Context& ctx_in, const YAML::Node& node, std::string path, std::string schema_path, int line,
       bool present)
      : ctx(&ctx_in),
        path_(std::move(path)),
        schema_path_(std::move(schema_path)),
        line_(line),
        present_(present) {
    if (!node.IsMap()) return;
    for (auto it = node.begin(); it != node.end(); ++it) {
      Entry e{"", it->first, it->second, false};
      if (!it->first.IsScalar()) {
        ctx->error(line_of(it->first), path_,
                   "a key is " + describe_node(it->first) + " (expected a plain key name)");
        continue;
      }
      e.key = it->first.Scalar();
      if (const Entry* first = find_entry(e.key)) {
        ctx->error(line_of(it->first), join_path(path_, e.key),
                   "duplicate key (first given on line " +
                       std::to_string(line_of(first->key_node)) + ")");
        continue;
      }
      entries_.push_back(std::move(e));
    }
  }

  const Schema& schema() const { return ctx->schema(); }
  std::string path(std::string_view key) const { return join_path(path_, key); }
  int line(std::string_view key) const {
    const Entry* e = find_entry(key);
    return e ? line_of(e->key_node) : line_;
  }

  const Entry* find_entry(std::string_view key) const {
    for (const Entry& e : entries_)
      if (e.key == key) return &e;
    return nullptr;
  }
  Entry* use_entry(std::string_view key) {
    for (Entry& e : entries_) {
      if (e.key == key) {
        e.used = true;
        return &e;
      }
    }
    return nullptr;
  }

  /// The key's documentation, checked against how the loader reads it.
  const KeyDoc* spec(std::string_view key, std::initializer_list<KeyType> types,
                     bool sequence = false) {
    asked_.insert(std::string(key));
    const KeyDoc* d = schema().find(join_path(schema_path_, key));
    if (!d) {
      ctx->internal(path(key), "the loader reads a key that is not documented");
      use_entry(key);
      return nullptr;
    }
    if (std::find(types.begin(), types.end(), d->type) == types.end()) {
      ctx->internal(path(key), "the loader reads the key with another type than documented");
      use_entry(key);
      return nullptr;
    }
    if (schema().is_sequence(*d) != sequence) {
      ctx->internal(path(key), sequence ? "the loader reads the key as a list, documented as one value"
                                        : "the loader reads the key as one value, documented as a list");
      use_entry(key);
      return nullptr;
    }
    return d;
  }

  /// The node to convert: the file's value, else the parsed default; nullopt when absent
  /// (after reporting it if the key is required).
  std::optional<Source> source(const KeyDoc& d, std::string_view key) {
    if (Entry* e = use_entry(key)) {
      const int vl = line_of(e->value);
      const int kl = line_of(e->key_node);
      // A scalar's own line is exact; a null value's mark points past it, so use the key's.
      return Source{e->value, (e->value.IsScalar() && vl > 0) ? vl : kl};
    }
    if (d.required) {
      ctx->error(line_, path(key), "missing required key (expected " + schema().expectation(d) + ")");
      return std::nullopt;
    }
    if (d.default_value.empty()) return std::nullopt;
    return Source{YAML::Load(d.default_value), 0};
  }

  bool scalar_check(const YAML::Node& n, int line, const std::string& p,
                    const std::string& expected) {
    if (n.IsNull() || !n.IsDefined()) {
      ctx->error(line, p, "has no value (expected " + expected + ")");
      return false;
    }
    if (!n.IsScalar() || n.Tag() == "!") {
      ctx->error(line, p, "expected " + expected + ", got " + describe_node(n));
      return false;
    }
    return true;
  }

  /// A number within the key's range. label: "" for the key itself, "x" ... for one
  /// coordinate of an element of a list of 3-vectors (reported at the element's path).
  std::optional<double> to_number(const YAML::Node& n, int line, const std::string& p,
                                  const KeyDoc& d, const std::string& what,
                                  const std::string& label = "") {
    if (!label.empty()) {
      if (n.IsNull() || !n.IsDefined()) {
        ctx->error(line, p, label + " has no value (expected " + what + ")");
        return std::nullopt;
      }
      if (!n.IsScalar() || n.Tag() == "!") {
        ctx->error(line, p, "expected " + what + " for " + label + ", got " + describe_node(n));
        return std::nullopt;
      }
    } else if (!scalar_check(n, line, p, what)) {
      return std::nullopt;
    }
    const std::string& text = n.Scalar();
    const std::string shown = label.empty() ? text : label + " = " + text;
    const auto v = parse_double(text);
    if (!v) {
      ctx->error(line, p,
                 "expected " + what + (label.empty() ? "" : " for " + label) + ", got " + quote(text));
      return std::nullopt;
    }
    if (!std::isfinite(*v)) {
      ctx->error(line, p,
                 shown + " is not a finite number (expected " +
                     (d.min && d.max ? "a finite number, " + range_expectation(d)
                                     : std::string("a finite number")) +
                     ")");
      return std::nullopt;
    }
    if ((d.min && *v < *d.min) || (d.max && *v > *d.max)) {
      ctx->error(line, p, shown + " is out of range (expected " + range_expectation(d) + ")");
      return std::nullopt;
    }
    return v;
  }

  std::optional<double> number(std::string_view key) {
    const KeyDoc* d = spec(key, {KeyType::number});
    if (!d) return std::nullopt;
    const auto src = source(*d, key);
    if (!src) return std::nullopt;
    const auto v = to_number(src->node, src->line, path(key), *d, "a number");
    if (!v) return std::nullopt;
    ctx->mark_good(path(key), src->line);
    return *v * unit_scale(d->unit);
  }

  std::optional<long long> integer64(std::string_view key) {
    const KeyDoc* d = spec(key, {KeyType::integer});
    if (!d) return std::nullopt;
    const auto src = source(*d, key);
    if (!src) return std::nullopt;
    const std::string p = path(key);
    if (!scalar_check(src->node, src->line, p, "an integer")) return std::nullopt;
    const std::string& text = src->node.Scalar();
    const auto v = parse_integer(text);
    if (!v) {
      ctx->error(src->line, p, "expected an integer, got " + quote(text));
      return std::nullopt;
    }
    if ((d->min && static_cast<double>(*v) < *d->min) ||
        (d->max && static_cast<double>(*v) > *d->max)) {
      ctx->error(src->line, p, text + " is out of range (expected " + range_expectation(*d) + ")");
      return std::nullopt;
    }
    ctx->mark_good(p, src->line);
    return *v;
  }

  std::optional<int> integer(std::string_view key) {
    const auto v = integer64(key);
    if (!v) return std::nullopt;
    if (*v < std::numeric_limits<int>::min() || *v > std::numeric_limits<int>::max()) {
      ctx->internal(path(key), "documented range exceeds int: read it with integer64()");
      ctx->mark_bad(path(key));
      return std::nullopt;
    }
    return static_cast<int>(*v);
  }

  std::optional<bool> boolean(std::string_view key) {
    const KeyDoc* d = spec(key, {KeyType::boolean});
    if (!d) return std::nullopt;
    const auto src = source(*d, key);
    if (!src) return std::nullopt;
    const std::string p = path(key);
    if (!scalar_check(src->node, src->line, p, "true or false")) return std::nullopt;
    const std::string l = lower(src->node.Scalar());
    bool v = false;
    if (l == "true" || l == "yes" || l == "on") {
      v = true;
    } else if (l == "false" || l == "no" || l == "off") {
      v = false;
    } else {
      ctx->error(src->line, p, "expected true or false, got " + quote(src->node.Scalar()));
      return std::nullopt;
    }
    ctx->mark_good(p, src->line);
    return v;
  }

  /// The scalar text of a string-like key; nullopt after reporting a non-scalar or an
  /// empty value (allowed only when the default is "").
  std::optional<Source> string_source(const KeyDoc& d, std::string_view key,
                                      const std::string& expected) {
    auto src = source(d, key);
    if (!src) return std::nullopt;
    const std::string p = path(key);
    const YAML::Node& n = src->node;
    if (n.IsNull() || !n.IsDefined()) {
      ctx->error(src->line, p, "has no value (expected " + expected + ")");
      return std::nullopt;
    }
    if (!n.IsScalar()) {
      ctx->error(src->line, p, "expected " + expected + ", got " + describe_node(n));
      return std::nullopt;
    }
    if (n.Scalar().empty() && d.default_value != "\"\"") {
      ctx->error(src->line, p, "is empty (expected " + expected + ")");
      return std::nullopt;
    }
    return src;
  }

  std::optional<std::string> text(std::string_view key) {
    const KeyDoc* d = spec(key, {KeyType::string, KeyType::path, KeyType::host});
    if (!d) return std::nullopt;
    const auto src = string_source(*d, key, schema().expectation(*d));
    if (!src) return std::nullopt;
    const std::string p = path(key);
    std::string v = src->node.Scalar();
    if (d->type == KeyType::path && !v.empty() && v.front() != '/') {
      ctx->error(src->line, p,
                 quote(v) + " is not an absolute path (expected a path starting with '/')");
      return std::nullopt;
    }
    if (d->type == KeyType::host && !valid_host(v)) {
      ctx->error(src->line, p,
                 quote(v) + " is not a host name or IP address (expected e.g. 192.168.0.10 or "
                             "robot.local)");
      return std::nullopt;
    }
    ctx->mark_good(p, src->line);
    return v;
  }

  std::optional<std::string> file_path(std::string_view key, const std::string& base_dir) {
    const KeyDoc* d = spec(key, {KeyType::path});
    if (!d) return std::nullopt;
    const auto src = string_source(*d, key, "a path (absolute, or relative to this file's folder)");
    if (!src) return std::nullopt;
    const std::string p = path(key);
    const std::string& v = src->node.Scalar();
    ctx->mark_good(p, src->line);
    if (v.empty()) return std::string();
    namespace fs = std::filesystem;
    fs::path fp(v);
    if (fp.is_relative()) {
      fp = (base_dir.empty() ? fs::path(".") : fs::path(base_dir)) / fp;
      std::error_code ec;
      fs::path abs = fs::absolute(fp, ec);
      if (!ec) fp = std::move(abs);
    }
    return fp.lexically_normal().string();
  }

  std::optional<std::string> choice(std::string_view key) {
    const KeyDoc* d = spec(key, {KeyType::choice});
    if (!d) return std::nullopt;
    const auto src = source(*d, key);
    if (!src) return std::nullopt;
    const std::string p = path(key);
    if (!scalar_check(src->node, src->line, p, "one of: " + join_list(d->choices)))
      return std::nullopt;
    const std::string& v = src->node.Scalar();
    if (std::find(d->choices.begin(), d->choices.end(), v) == d->choices.end()) {
      ctx->error(src->line, p,
                 "unknown " + schema().choice_noun(*d) + " " + quote(v) + " (expected one of: " +
                     join_list(d->choices) + ")");
      return std::nullopt;
    }
    ctx->mark_good(p, src->line);
    return v;
  }

  /// One [x, y, z]: errors of the list at p, of a number at p[i] (element_path false) or,
  /// for an element of a list of 3-vectors, at p naming the coordinate.
  std::optional<Vec3> to_vec3(const YAML::Node& n, int line, const std::string& p,
                              const KeyDoc& d, bool element) {
    const std::string expected = single_expectation(d);
    if (n.IsNull() || !n.IsDefined()) {
      ctx->error(line, p, "has no value (expected " + expected + ")");
      return std::nullopt;
    }
    if (!n.IsSequence()) {
      ctx->error(line, p, "expected " + expected + ", got " + describe_node(n));
      return std::nullopt;
    }
    if (n.size() != 3) {
      ctx->error(line, p,
                 "has " + std::to_string(n.size()) + " element" + (n.size() == 1 ? "" : "s") +
                     " (expected " + expected + ")");
      return std::nullopt;
    }
    static const char* const kLabels[] = {"x", "y", "z"};
    Vec3 out;
    bool ok = true;
    for (std::size_t i = 0; i < 3; ++i) {
      const YAML::Node el = n[i];
      const int el_line = line_of(el) > 0 ? line_of(el) : line;
      const auto v = element ? to_number(el, el_line, p, d, "a number", kLabels[i])
                             : to_number(el, el_line, indexed(p, i), d, "a number");
      if (!v) {
        ok = false;
        continue;
      }
      out[static_cast<Eigen::Index>(i)] = *v * unit_scale(d.unit);
    }
    if (!ok) return std::nullopt;
    return out;
  }

  std::optional<Vec3> vec3(std::string_view key) {
    const KeyDoc* d = spec(key, {KeyType::vector3});
    if (!d) return std::nullopt;
    const auto src = source(*d, key);
    if (!src) return std::nullopt;
    const std::string p = path(key);
    const auto v = to_vec3(src->node, src->line, p, *d, false);
    if (!v) return std::nullopt;
    ctx->mark_good(p, src->line);
    return v;
  }

  std::optional<std::vector<Vec3>> vec3_list(std::string_view key) {
    const KeyDoc* d = spec(key, {KeyType::vector3}, true);
    if (!d) return std::nullopt;
    const auto src = source(*d, key);
    if (!src) return std::nullopt;
    const std::string p = path(key);
    const YAML::Node& n = src->node;
    const std::string expected = schema().expectation(*d);
    if (n.IsNull() || !n.IsDefined()) {
      ctx->error(src->line, p, "has no value (expected " + expected + ")");
      return std::nullopt;
    }
    if (!n.IsSequence()) {
      ctx->error(src->line, p, "expected " + expected + ", got " + describe_node(n));
      return std::nullopt;
    }
    bool ok = true;
    if (n.size() < schema().min_items(*d)) {
      ctx->error(src->line, p,
                 "has " + std::to_string(n.size()) + " element" + (n.size() == 1 ? "" : "s") +
                     " (expected " + expected + ")");
      ok = false;
    }
    std::vector<Vec3> out;
    out.reserve(n.size());
    for (std::size_t i = 0; i < n.size(); ++i) {
      const YAML::Node el = n[i];
      const int el_line = line_of(el) > 0 ? line_of(el) : src->line;
      const auto v = to_vec3(el, el_line, indexed(p, i), *d, true);
      if (!v) {
        ok = false;
        continue;
      }
      out.push_back(*v);
    }
    if (!ok) return std::nullopt;
    ctx->mark_good(p, src->line);
    return out;
  }

  std::optional<MapReader> mapping(std::string_view key) {
    const KeyDoc* d = spec(key, {KeyType::mapping});
    if (!d) return std::nullopt;
    const std::string p = path(key);
    const std::string sp = join_path(schema_path_, key);
    Entry* e = use_entry(key);
    if (!e) {
      if (d->required) {
        ctx->error(line_, p, "missing required key (expected a mapping)");
        return std::nullopt;
      }
      return MapReaderAccess::make(*ctx, YAML::Node(), p, sp, line_, false);
    }
    const int kl = line_of(e->key_node);
    ctx->record_line(p, kl);
    if (e->value.IsNull()) return MapReaderAccess::make(*ctx, YAML::Node(), p, sp, kl, true);
    if (!e->value.IsMap()) {
      ctx->error(kl, p, "expected a mapping, got " + describe_node(e->value));
      return std::nullopt;
    }
    return MapReaderAccess::make(*ctx, e->value, p, sp, kl, true);
  }

  std::vector<MapReader> mappings(std::string_view key) {
    std::vector<MapReader> out;
    const KeyDoc* d = spec(key, {KeyType::mapping}, true);
    if (!d) return out;
    const std::string p = path(key);
    const std::string expected = schema().expectation(*d);
    Entry* e = use_entry(key);
    if (!e) {
      if (d->required) ctx->error(line_, p, "missing required key (expected " + expected + ")");
      return out;
    }
    const int kl = line_of(e->key_node);
    ctx->record_line(p, kl);
    const YAML::Node& n = e->value;
    const std::size_t min = schema().min_items(*d);
    if (n.IsNull()) {
      if (min > 0) ctx->error(kl, p, "has no value (expected " + expected + ")");
      return out;
    }
    if (!n.IsSequence()) {
      ctx->error(kl, p, "expected " + expected + ", got " + describe_node(n));
      return out;
    }
    bool ok = true;
    if (n.size() < min) {
      ctx->error(kl, p,
                 "has " + std::to_string(n.size()) + " element" + (n.size() == 1 ? "" : "s") +
                     " (expected " + expected + ")");
      ok = false;
    }
    const std::string element_schema = join_path(schema_path_, key) + "[]";
    for (std::size_t i = 0; i < n.size(); ++i) {
      const YAML::Node el = n[i];
      const std::string ep = indexed(p, i);
      const int el_line = line_of(el) > 0 ? line_of(el) : kl;
      if (!el.IsMap()) {
        ctx->error(el_line, ep, "expected a mapping, got " + describe_node(el));
        ok = false;
        continue;
      }
      ctx->record_line(ep, el_line);
      out.push_back(MapReaderAccess::make(*ctx, el, ep, element_schema, el_line, true));
    }
    if (ok) ctx->mark_good(p, kl);
    return out;
  }

  const YAML::Node* list_node(std::string_view key) const {
    const Entry* e = find_entry(key);
    return (e && e->value.IsSequence()) ? &e->value : nullptr;
  }

  void missing(std::string_view key) {
    const KeyDoc* d = schema().find(join_path(schema_path_, key));
    std::string expected = d ? schema().expectation(*d) : std::string("a value");
    if (d && !d->required_when.empty()) expected += ", required when " + d->required_when;
    ctx->error(line_, path(key), "missing required key (expected " + expected + ")");
    ctx->mark_bad(path(key));
  }

  std::string suggestion(const std::string& key) const {
    const std::vector<std::string>& known = schema().children_of(schema_path_);
    const std::string lk = lower(key);
    std::string best;
    std::size_t best_d = std::numeric_limits<std::size_t>::max();
    for (const std::string& k : known) {
      const std::size_t dist = edit_distance(lk, k);
      const std::size_t limit = std::max<std::size_t>(1, std::min<std::size_t>(3, k.size() / 4));
      const bool unit_missing = k.size() > lk.size() && k.compare(0, lk.size(), lk) == 0 &&
                                k[lk.size()] == '_' && !lk.empty();
      if ((dist <= limit || unit_missing) && dist < best_d) {
        best = k;
        best_d = dist;
      }
    }
    if (!best.empty()) return " (did you mean '" + best + "'?)";
    // The same name elsewhere: prefer the one sharing the longest prefix with this mapping.
    std::string elsewhere;
    std::size_t best_common = 0;
    for (const KeyDoc& k : schema().keys()) {
      if (lk.size() < 4 || leaf_of(k.path) != lk) continue;  // not for 'a', 'k', 'cpu'...
      std::size_t common = 0;
      while (common < k.path.size() && common < schema_path_.size() &&
             k.path[common] == schema_path_[common])
        ++common;
      if (elsewhere.empty() || common > best_common) {
        elsewhere = k.path;
        best_common = common;
      }
    }
    if (!elsewhere.empty()) return " (did you mean '" + elsewhere + "'?)";
    if (known.empty()) return " (expected no keys here)";
    return " (expected one of: " + join_list(known) + ")";
  }

  void finish() {
    if (finished_) return;
    finished_ = true;
    for (const Entry& e : entries_) {
      if (e.used) continue;
      ctx->error(line_of(e.key_node), path(e.key), "unknown key" + suggestion(e.key));
    }
    for (const std::string& child : schema().children_of(schema_path_)) {
      if (asked_.count(child) == 0)
        ctx->internal(path(child), "documented key is never read by the loader");
    }
  }
};

MapReader MapReaderAccess::make(Context& ctx, const YAML::Node& node, std::string path,
                                std::string schema_path, int line, bool present) {
  return MapReader(std::make_unique<MapReader::Impl>(ctx, node, std::move(path),
                                                     std::move(schema_path), line, present));
}

MapReader::MapReader(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
MapReader::MapReader(MapReader&&) noexcept = default;
MapReader& MapReader::operator=(MapReader&&) noexcept = default;
MapReader::~MapReader() = default;

bool MapReader::present() const { return impl_->present_; }
const std::string& MapReader::path() const { return impl_->path_; }
const std::string& MapReader::schema_path() const { return impl_->schema_path_; }
int MapReader::line() const { return impl_->line_; }
std::string MapReader::path(std::string_view key) const { return impl_->path(key); }
bool MapReader::has(std::string_view key) const { return impl_->find_entry(key) != nullptr; }
int MapReader::line(std::string_view key) const { return impl_->line(key); }
void MapReader::error(std::string_view key, std::string message) {
  impl_->ctx->error(line(key), path(key), std::move(message));
  impl_->ctx->mark_bad(path(key));
}
void MapReader::missing(std::string_view key) { impl_->missing(key); }
std::string MapReader::item_path(std::string_view key, std::size_t i) const {
  return indexed(path(key), i);
}
int MapReader::item_line(std::string_view key, std::size_t i) const {
  const YAML::Node* n = impl_->list_node(key);
  if (n && i < n->size()) {
    const int l = line_of((*n)[i]);
    if (l > 0) return l;
  }
  return line(key);
}
void MapReader::item_error(std::string_view key, std::size_t i, std::string message) {
  impl_->ctx->error(item_line(key, i), item_path(key, i), std::move(message));
  impl_->ctx->mark_bad(path(key));
}
Context& MapReader::context() { return *impl_->ctx; }

std::optional<double> MapReader::number(std::string_view key) { return impl_->number(key); }
std::optional<int> MapReader::integer(std::string_view key) { return impl_->integer(key); }
std::optional<long long> MapReader::integer64(std::string_view key) {
  return impl_->integer64(key);
}
std::optional<bool> MapReader::boolean(std::string_view key) { return impl_->boolean(key); }
std::optional<std::string> MapReader::text(std::string_view key) { return impl_->text(key); }
std::optional<std::string> MapReader::file_path(std::string_view key, const std::string& base_dir) {
  return impl_->file_path(key, base_dir);
}
std::optional<std::string> MapReader::choice(std::string_view key) { return impl_->choice(key); }
std::optional<Vec3> MapReader::vec3(std::string_view key) { return impl_->vec3(key); }
std::optional<MapReader> MapReader::mapping(std::string_view key) { return impl_->mapping(key); }
std::vector<MapReader> MapReader::mappings(std::string_view key) { return impl_->mappings(key); }
std::optional<std::vector<Vec3>> MapReader::vec3_list(std::string_view key) {
  return impl_->vec3_list(key);
}
void MapReader::finish() { impl_->finish(); }

// ---------------------------------------------------------------------------------------
// Files.

std::vector<ConfigError> read_document(const Schema& schema, const std::string& yaml_text,
                                       const std::string& file_name,
                                       const std::function<void(MapReader& root)>& read) {
  Context ctx(schema, file_name);
  try {
    YAML::Node doc;
    int second_document_line = 0;
    try {
      doc = YAML::Load(yaml_text);
      second_document_line = second_document(yaml_text);
    } catch (const YAML::Exception& e) {
      ctx.error(e.mark.is_null() ? 0 : e.mark.line + 1, "",
                "YAML syntax error: " + e.msg +
                    (e.mark.is_null() ? std::string()
                                      : " at column " + std::to_string(e.mark.column + 1)) +
                    " (expected valid YAML: check the indentation and quoting here and on the "
                    "line before)");
      return ctx.take_errors();
    }
    if (second_document_line != 0) {
      ctx.error(second_document_line, "",
                "a second YAML document starts here (expected exactly one document; remove the "
                "'---' separator)");
      return ctx.take_errors();
    }
    if (doc.IsNull()) {
      const int content = first_content_line(yaml_text);
      if (content == 0)
        ctx.error(0, "", "the file is empty (expected " + schema.top_level_expectation() + ")");
      else
        ctx.error(content, "", "no " + std::string(last_word(schema.file_kind())) +
                                   " could be read from here (expected " +
                                   schema.top_level_expectation() + ")");
      return ctx.take_errors();
    }
    if (!doc.IsMap()) {
      ctx.error(line_of(doc), "", "the top level is " + describe_node(doc) + " (expected " +
                                      schema.top_level_expectation() + ")");
      return ctx.take_errors();
    }
    MapReader root = MapReaderAccess::make(ctx, doc, "", "", 0, true);
    read(root);
    root.finish();
  } catch (const std::exception& e) {
    ctx.error(0, "", std::string("internal error: ") + e.what());
  } catch (...) {
    ctx.error(0, "", "internal error: unknown exception");
  }
  return ctx.take_errors();
}

FileText read_text_file(const std::string& path, const Schema& schema) {
  FileText out;
  auto unreadable = [&](const std::string& why) {
    out.text.clear();
    out.error = ConfigError{path, 0, "", "cannot read the file (" + why + ")"};
    return out;
  };
  try {
    std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "rb"), &std::fclose);
    if (!f) return unreadable(std::strerror(errno));
    char buf[65536];
    constexpr std::size_t kMaxBytes = 16u << 20;
    for (;;) {
      const std::size_t n = std::fread(buf, 1, sizeof buf, f.get());
      out.text.append(buf, n);
      if (n < sizeof buf) break;
      if (out.text.size() > kMaxBytes)
        return unreadable("larger than 16 MiB: not a " + schema.file_kind());
    }
    if (std::ferror(f.get())) return unreadable(std::strerror(errno));
    return out;
  } catch (const std::exception& e) {
    return unreadable(e.what());
  }
}

}  // namespace seamtrack::config
