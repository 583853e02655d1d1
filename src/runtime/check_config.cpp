#include "seamtrack/runtime/check_config.hpp"

#include "seamtrack/config/cell_config.hpp"

#include <ostream>

namespace seamtrack {

int check_config(const std::string& path, std::ostream& out, std::ostream& err) {
  const config::LoadResult r = config::load_cell_config(path);
  if (r.unreadable) {
    for (const auto& e : r.errors) err << e.to_string() << '\n';
    return kConfigUnreadable;
  }
  if (!r.ok()) {
    for (const auto& e : r.errors) err << e.to_string() << '\n';
    err << path << ": " << r.errors.size() << (r.errors.size() == 1 ? " error" : " errors") << '\n';
    return kConfigInvalid;
  }
  out << path << ": ok: " << config::summary(*r.config) << '\n';
  return kConfigValid;
}

}  // namespace seamtrack
