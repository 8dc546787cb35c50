// Numbers as reports (eval's report.md, fit's summary.md) print them.
#pragma once

#include <string>

namespace canomap {

// A fraction as "12.3%"; "-" where there is no value (NaN or infinite).
std::string percentText(double fraction);
// A number by a printf format ("%.1f" unless told); "-" where there is no value.
std::string numberText(double value, const char* format = "%.1f");

}  // namespace canomap
