#include "canomap/core/coco_rle.hpp"

#include "canomap/core/error.hpp"

namespace canomap {

std::string encodeCocoRle(const std::vector<uint8_t>& mask, int width, int height) {
  std::vector<int64_t> counts;
  uint8_t current = 0;
  int64_t run = 0;
  for (int x = 0; x < width; ++x)
    for (int y = 0; y < height; ++y) {
      const uint8_t m = mask[size_t(y) * width + x] ? 1 : 0;
      if (m != current) {
        counts.push_back(run);
        run = 0;
        current = m;
      }
      ++run;
    }
  counts.push_back(run);
  std::string s;
  for (size_t i = 0; i < counts.size(); ++i) {
    int64_t x = counts[i];
    if (i > 2) x -= counts[i - 2];
    bool more = true;
    while (more) {
      int64_t c = x & 0x1f;
      x >>= 5;  // arithmetic shift, as in C for the negative deltas
      more = (c & 0x10) ? x != -1 : x != 0;
      if (more) c |= 0x20;
      s.push_back(char(c + 48));
    }
  }
  return s;
}

std::vector<uint8_t> decodeCocoRle(const std::string& s, int width, int height) {
  std::vector<int64_t> counts;
  size_t p = 0;
  while (p < s.size()) {
    int64_t x = 0;
    int k = 0;
    bool more = true;
    while (more) {
      if (p >= s.size()) throw Error("truncated RLE string");
      const int64_t c = int64_t(s[p]) - 48;
      x |= (c & 0x1f) << (5 * k);
      more = c & 0x20;
      ++p, ++k;
      if (!more && (c & 0x10)) x |= -1ll << (5 * k);
    }
    if (counts.size() > 2) x += counts[counts.size() - 2];
    counts.push_back(x);
  }
  std::vector<uint8_t> mask(size_t(width) * height, 0);
  int64_t at = 0;
  uint8_t value = 0;
  for (int64_t c : counts) {
    if (c < 0 || at + c > int64_t(mask.size())) throw Error("RLE runs do not fit a " + std::to_string(width) + "x" + std::to_string(height) + " image");
    for (int64_t i = 0; i < c; ++i, ++at) mask[size_t(at % height) * width + size_t(at / height)] = value;
    value ^= 1;
  }
  if (at != int64_t(mask.size())) throw Error("RLE covers " + std::to_string(at) + " of " + std::to_string(mask.size()) + " pixels");
  return mask;
}

}  // namespace canomap
