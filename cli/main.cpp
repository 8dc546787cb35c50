// canomap: one executable, one verb per stage (../shared/DESIGN.md).
#include <CLI/CLI.hpp>

#include <cstdio>
#include <iostream>

#include "canomap/annotator/prepare.hpp"
#include "canomap/core/error.hpp"
#include "canomap/core/progress.hpp"
#include "canomap/core/version.hpp"

namespace {

int runPrepare(const std::string& scan, const std::string& out, const canomap::PrepareOptions& options) {
  const canomap::PrepareReport report = canomap::prepareObject(scan, out, options);
  std::printf("wrote %s: %lld canonical vertices (%lld render), diameter %.4f m\n", report.bundle.c_str(),
              (long long)report.canonical_vertices, (long long)report.render_vertices, report.diameter_m);
  double total = 0;
  for (const auto& [step, s] : report.step_seconds) {
    std::printf("  %-14s %8.2f s\n", step.c_str(), s);
    total += s;
  }
  std::printf("  %-14s %8.2f s\n", "total", total);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"canomap: a robot's perception of a new object from a phone scan"};
  app.set_version_flag("--version", canomap::toolVersion());
  app.require_subcommand(1);

  canomap::PrepareOptions prep;
  std::string scan, out, frame = "pca", axis = "auto";
  bool no_symmetry = false, quiet = false;
  auto* prepare = app.add_subcommand("prepare", "Scanned mesh -> object bundle (canonical mesh, LBO basis, geodesics, symmetry)");
  prepare->add_option("SCAN", scan, "Mesh file: OBJ (+MTL, textures), PLY, OFF, STL, glTF/GLB, or anything assimp reads")
      ->required()->check(CLI::ExistingFile);
  prepare->add_option("-o,--output", out, "Bundle folder to create")->required();
  prepare->add_option("--name", prep.name, "Object name (default: the scan's file stem)");
  auto* units = prepare->add_option("--units", prep.units, "Units of the scan")->check(CLI::IsMember({"m", "cm", "mm"}))->capture_default_str();
  prepare->add_option("--diameter", prep.target_diameter_m, "Rescale so the object's diameter is D metres (scans of unknown units)")
      ->check(CLI::PositiveNumber)->excludes(units);
  prepare->add_option("--frame", frame, "Canonical frame: pca (centred principal axes, largest = x) or keep")
      ->check(CLI::IsMember({"pca", "keep"}))->capture_default_str();
  prepare->add_option("--vertices", prep.max_canonical_vertices, "Simplify the canonical mesh to at most this many vertices")
      ->check(CLI::Range(int64_t{4}, int64_t{10'000'000}))->capture_default_str();
  prepare->add_option("--lbo", prep.lbo_eigenpairs, "Number K of Laplace-Beltrami eigenpairs")->check(CLI::Range(1, 4096))->capture_default_str();
  prepare->add_option("--geodesic-limit", prep.geodesic_vertex_limit, "Refuse all-pairs geodesics above this many canonical vertices")
      ->check(CLI::PositiveNumber)->capture_default_str();
  prepare->add_flag("--no-symmetry", no_symmetry, "The object has no mirror symmetry: write no symmetry map");
  prepare->add_option("--symmetry-axis", axis, "Mirror plane normal: x, y, z or auto (best match)")
      ->check(CLI::IsMember({"x", "y", "z", "auto"}))->capture_default_str();
  prepare->add_option("--weld-tolerance", prep.weld_tolerance, "Weld vertices closer than this fraction of the bounding-box diagonal")
      ->check(CLI::Range(0.0, 0.01))->capture_default_str();
  prepare->add_option("--heat-time", prep.heat.time_factor, "Heat-method time step as a multiple of the squared mean edge length")
      ->check(CLI::PositiveNumber)->capture_default_str();
  prepare->add_option("-j,--threads", prep.threads, "Threads (0: all cores)")->check(CLI::NonNegativeNumber)->capture_default_str();
  prepare->add_flag("--resume", prep.resume, "Continue an interrupted run from OUTPUT.partial/");
  prepare->add_flag("-f,--force", prep.overwrite, "Replace an existing bundle");
  prepare->add_flag("-q,--quiet", quiet, "No progress output");

  std::string info_dir;
  bool verify = false;
  auto* info = app.add_subcommand("info", "Print an object bundle's object.json in words");
  info->add_option("OBJ", info_dir, "Object bundle folder")->required()->check(CLI::ExistingDirectory);
  info->add_flag("--verify", verify, "Check every file's size and SHA-256 against object.json");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "canomap: error: %s (see canomap --help)\n", e.what());
    return 2;
  }

  canomap::installInterruptHandler();
  try {
    if (*prepare) {
      prep.frame = frame == "keep" ? canomap::FrameMode::Keep : canomap::FrameMode::Pca;
      prep.symmetry = !no_symmetry;
      prep.symmetry_axis = axis == "x" ? 0 : axis == "y" ? 1 : axis == "z" ? 2 : -1;
      prep.show_progress = !quiet;
      return runPrepare(scan, out, prep);
    }
    if (*info) {
      std::cout << canomap::describeBundle(info_dir, verify);
      return 0;
    }
  } catch (const canomap::Interrupted&) {
    std::fprintf(stderr, "canomap: interrupted\n");
    return 130;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "canomap: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
