#include "seamtrack/hal/error_text.hpp"

#include <cstdio>
#include <cstring>

namespace seamtrack::hal {

void ErrorText::vset(const char* fmt, va_list ap) noexcept { std::vsnprintf(buf_, kLen, fmt, ap); }

void ErrorText::set(const char* fmt, ...) noexcept {
  va_list ap;
  va_start(ap, fmt);
  vset(fmt, ap);
  va_end(ap);
}

const char* ErrorRing::vformat(const char* current, const char* fmt, va_list ap) noexcept {
  char tmp[kLen];
  std::vsnprintf(tmp, sizeof tmp, fmt, ap);
  if (current != nullptr && std::strncmp(current, tmp, sizeof tmp) == 0) return current;
  char* slot = buf_[next_ % kSlots];
  ++next_;
  std::memcpy(slot, tmp, sizeof tmp);
  return slot;
}

const char* ErrorRing::format(const char* current, const char* fmt, ...) noexcept {
  va_list ap;
  va_start(ap, fmt);
  const char* r = vformat(current, fmt, ap);
  va_end(ap);
  return r;
}

}  // namespace seamtrack::hal
