// printf-style formatting of event texts (rare: transitions, commands, calibration steps), shared
// by the session sources. Samples never format.
#pragma once

#include <cstdarg>
#include <cstdio>
#include <string>

namespace rehab::session::detail {

std::string format(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
inline std::string format(const char* fmt, ...) {
  char buffer[320];
  va_list args;
  va_start(args, fmt);
  std::vsnprintf(buffer, sizeof buffer, fmt, args);
  va_end(args);
  return buffer;
}

}  // namespace rehab::session::detail
