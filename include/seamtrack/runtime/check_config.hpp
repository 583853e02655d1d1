#pragma once
// `--check-config FILE`, shared by seamtrackd and `seamtrack check-config`.
#include <iosfwd>
#include <string>

namespace seamtrack {

/// Exit codes of a config check.
enum ConfigCheckExit : int { kConfigValid = 0, kConfigUnreadable = 1, kConfigInvalid = 2 };

/// Loads and validates FILE. Valid: one summary line on `out`, returns 0. Invalid: every
/// error, one per line ("file:line: key.path: what is wrong (expected ...)") on `err`,
/// returns 2. Unreadable or missing: the reason on `err`, returns 1.
int check_config(const std::string& path, std::ostream& out, std::ostream& err);

}  // namespace seamtrack
