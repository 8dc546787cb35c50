// Curves as a PNG (no plotting library in Debian's C++ stack that fits: a small rasterizer on
// OpenCV's drawing functions). Training curves, evaluation recall curves and histograms.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace canomap {

struct Curve {
  std::string name;
  std::vector<double> x, y;
};
// One panel per group of curves, stacked vertically; each panel scales its own y axis.
void plotCurves(const std::filesystem::path& png, const std::vector<std::pair<std::string, std::vector<Curve>>>& panels,
                const std::string& x_label = "step");

}  // namespace canomap
