// The `canomap grasp` verb: flags in, robot/ calls out.
#pragma once

#include <CLI/CLI.hpp>

#include <filesystem>
#include <string>

#include "canomap/robot/grasp.hpp"

namespace canomap::cli {

struct GraspArgs {
  CLI::App* grasp = nullptr;
  std::string poses, model, bundle, extrinsics, depth, gripper = "robotiq-2f85", robots, send;
  std::filesystem::path output;
  double depth_scale_mm = 1.0;
  int instance = -1;
  bool handoff = false, viz = false, simulate = false, sim_trace = false;
  GraspOptions options;
};

void addGraspCommand(CLI::App& app, GraspArgs& args);
int runGraspCommand(GraspArgs& args);

}  // namespace canomap::cli
