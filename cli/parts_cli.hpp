// The `canomap parts` verbs: flags in, parts/ calls out.
#pragma once

#include <CLI/CLI.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "canomap/parts/ui.hpp"

namespace canomap::cli {

struct PartsArgs {
  CLI::App *parts = nullptr, *serve = nullptr, *add = nullptr, *list = nullptr, *remove = nullptr, *mirror = nullptr, *render = nullptr;
  std::string bundle, file, name, as, color, png;
  std::vector<int64_t> seeds;
  std::vector<std::string> seed_points;
  double radius_m = 0;
  bool replace = false;
  int view_size = 560;
  ServeOptions serve_options;
};

void addPartsCommands(CLI::App& app, PartsArgs& args);
int runPartsCommand(const PartsArgs& args);

}  // namespace canomap::cli
