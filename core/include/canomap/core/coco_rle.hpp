// COCO's compressed run-length encoding of binary masks (pycocotools' string form: column-major
// runs starting with zeros, deltas against the run two back, 5 bits per character offset by 48).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace canomap {

std::string encodeCocoRle(const std::vector<uint8_t>& row_major_mask, int width, int height);
// Throws Error on a string that is truncated or does not cover exactly width x height pixels.
std::vector<uint8_t> decodeCocoRle(const std::string& counts, int width, int height);

}  // namespace canomap
