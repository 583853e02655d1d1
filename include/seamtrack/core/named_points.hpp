#pragma once
// A fixed-capacity list of named values: no allocation, for real-time paths and per-frame
// results (feature points of a joint, fitted lines, ...). Names are string literals (or
// other strings that outlive the list).
#include <array>
#include <cstddef>
#include <string_view>

namespace seamtrack {

/// A fixed-capacity list of named values (names are string literals owned by the library).
template <class T, int N>
class NamedPoints {
 public:
  struct Entry {
    std::string_view name;
    T value;
  };
  /// Adds or replaces; returns false (and drops it) when full.
  bool set(std::string_view name, const T& v) {
    for (int i = 0; i < count_; ++i) {
      if (items_[static_cast<std::size_t>(i)].name == name) {
        items_[static_cast<std::size_t>(i)].value = v;
        return true;
      }
    }
    if (count_ >= N) return false;
    items_[static_cast<std::size_t>(count_++)] = Entry{name, v};
    return true;
  }
  const T* find(std::string_view name) const {
    for (int i = 0; i < count_; ++i) {
      if (items_[static_cast<std::size_t>(i)].name == name) {
        return &items_[static_cast<std::size_t>(i)].value;
      }
    }
    return nullptr;
  }
  bool contains(std::string_view name) const { return find(name) != nullptr; }
  void clear() { count_ = 0; }
  int size() const { return count_; }
  bool empty() const { return count_ == 0; }
  const Entry& operator[](int i) const { return items_[static_cast<std::size_t>(i)]; }
  const Entry* begin() const { return items_.data(); }
  const Entry* end() const { return items_.data() + count_; }

 private:
  std::array<Entry, static_cast<std::size_t>(N)> items_{};
  int count_ = 0;
};

}  // namespace seamtrack
