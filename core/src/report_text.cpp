#include "canomap/core/report_text.hpp"

#include <cmath>
#include <cstdio>

namespace canomap {

std::string percentText(double fraction) { return numberText(100 * fraction, "%.1f%%"); }

std::string numberText(double value, const char* format) {
  if (!std::isfinite(value)) return "-";
  char b[64];
  std::snprintf(b, sizeof b, format, value);
  return b;
}

}  // namespace canomap
