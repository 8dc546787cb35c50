// "WxH" command-line values (generate --resolution, train --input, fit --resolution/--input).
#pragma once

#include <cstdio>
#include <optional>
#include <string>
#include <utility>

namespace canomap::cli {

// Width and height from "WxH" (or "WXH"), each within [min, max]; nullopt otherwise.
inline std::optional<std::pair<int, int>> parseWxH(const std::string& text, int min, int max) {
  int w = 0, h = 0;
  char x = 0, rest = 0;
  if (std::sscanf(text.c_str(), "%d%c%d%c", &w, &x, &h, &rest) != 3 || (x != 'x' && x != 'X') || w < min || h < min || w > max || h > max) return std::nullopt;
  return std::make_pair(w, h);
}

}  // namespace canomap::cli
