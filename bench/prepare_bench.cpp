// `prepare` step by step on one mesh, with the numbers issue #2 asks for: a per-step breakdown,
// the eigensolve against SciPy's eigsh on the same matrices (run by run_prepare_bench.sh in the
// same run), and geodesic throughput in sources/s.
// Usage: prepare_bench MESH OUT_DIR [K=256] [MAX_VERTICES=25000] [THREADS=0] [STEPS=all|eigensolve|stall]
// (eigensolve: our block solver only, no Spectra, geodesics or symmetry, to time solver changes;
// stall: the same with a tolerance it cannot reach, to time how soon it gives up for Spectra)
#include <unsupported/Eigen/SparseExtra>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "../prepare/src/steps.hpp"
#include "canomap/prepare/geodesics.hpp"
#include "canomap/prepare/laplacian.hpp"
#include "canomap/prepare/lbo.hpp"
#include "canomap/prepare/mesh_cleanup.hpp"
#include "canomap/prepare/symmetry.hpp"
#include "canomap/core/mesh_io.hpp"
#include "canomap/core/npy.hpp"
#include "canomap/core/threads.hpp"

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s MESH OUT_DIR [K] [MAX_VERTICES] [THREADS] [all|eigensolve]\n", argv[0]);
    return 2;
  }
  const std::filesystem::path out = argv[2];
  std::filesystem::create_directories(out);
  const int k = argc > 3 ? std::atoi(argv[3]) : 256;
  const int64_t max_vertices = argc > 4 ? std::atoll(argv[4]) : 25000;
  const int threads = argc > 5 && std::atoi(argv[5]) > 0 ? std::atoi(argv[5]) : canomap::defaultThreadCount();
  const bool stall = argc > 6 && std::string(argv[6]) == "stall";
  const bool eigensolve_only = argc > 6 && (std::string(argv[6]) == "eigensolve" || stall);

  auto t = Clock::now();
  canomap::TriangleMesh scan = canomap::loadMesh(argv[1]);
  const double t_load = since(t);
  t = Clock::now();
  canomap::WeldedMesh welded = canomap::detail::cleanAndWeld(std::move(scan), 1e-6, argv[1]).welded;
  // Metres, diameter 0.3, as prepare --diameter 0.3 would make it; then the canonical surface as
  // prepare makes it (floaters dropped, alpha wrap of a model in several pieces, simplification).
  welded.mesh.vertices *= 0.3 / canomap::vertexDiameter(welded.mesh.vertices);
  canomap::PrepareOptions prepare_options;
  prepare_options.max_canonical_vertices = max_vertices;
  const canomap::TopologyReport topology = canomap::analyzeTopology(welded.mesh.vertexCount(), welded.mesh.faces);
  canomap::TriangleMesh mesh =
      canomap::detail::canonicalSurface(welded.mesh, topology, canomap::boundingBoxDiagonal(welded.mesh.vertices), prepare_options, argv[1]).mesh;
  const double t_clean = since(t);
  const int64_t n = mesh.vertexCount();

  t = Clock::now();
  const canomap::Laplacian lap = canomap::buildLaplacian(mesh.vertices, mesh.faces);
  const double t_laplacian = since(t);
  Eigen::saveMarket(lap.stiffness, (out / "L.mtx").string());
  Eigen::saveMarket(lap.massMatrix(), (out / "M.mtx").string());

  canomap::LboOptions lbo_options;
  lbo_options.eigenpairs = k;
  if (stall) {
    lbo_options.block_tolerance = 1e-20;
    lbo_options.block_attainable_ulps = 0;
  }
  if (!eigensolve_only) {  // Spectra's Lanczos on the same problem, for the record
    canomap::LboOptions spectra = lbo_options;
    spectra.solver = canomap::EigenSolverKind::Spectra;
    const auto t0 = Clock::now();
    const canomap::LboBasis b = canomap::computeLbo(lap, spectra);
    std::printf("spectra lanczos (ncv = 2K + 1): %.2f s, %d restarts\n", since(t0), b.iterations);
  }
  t = Clock::now();
  const canomap::LboBasis lbo = canomap::computeLbo(lap, lbo_options);
  const double t_eigen = since(t);
  canomap::writeNpy(out / "eigenvalues.npy", canomap::DType::Float64, {k}, lbo.eigenvalues.data());
  std::ofstream(out / "shift.txt") << lbo.shift << "\n";
  if (eigensolve_only) {
    std::printf("eigensolve %.2f s (%s, %d restarts, residual %.2g, attainable %.2g)\n", t_eigen, lbo.solver.c_str(), lbo.iterations,
                lbo.max_residual, lbo.attainable_residual);
    if (!lbo.fallback.empty()) std::printf("fallback after %.2f s: %s\n", lbo.fallback_after_s, lbo.fallback.c_str());
    std::printf("eigensolve_seconds %.3f\n", t_eigen);
    return 0;
  }

  canomap::MappedNpy geodesics = canomap::MappedNpy::create(out / "geodesics.npy", canomap::DType::Float16, {n, n});
  std::vector<uint8_t> done;
  canomap::AllPairsOptions geo_options;
  geo_options.threads = threads;
  geo_options.show_progress = false;
  t = Clock::now();
  canomap::allPairsGeodesics(lap, geodesics, done, geo_options);
  const double t_geodesics = since(t);

  t = Clock::now();
  const canomap::SymmetryMap sym = canomap::findMirrorSymmetry(mesh.vertices, 0.3);
  const double t_symmetry = since(t);

  std::printf("mesh: %lld vertices (canonical), K = %d, %d threads\n", (long long)n, k, threads);
  std::printf("  %-12s %8.2f s\n  %-12s %8.2f s\n  %-12s %8.2f s\n  %-12s %8.2f s  (%s, %d restarts)\n  %-12s %8.2f s\n  %-12s %8.2f s\n",
              "load", t_load, "cleanup", t_clean, "laplacian", t_laplacian, "eigensolve", t_eigen, lbo.solver.c_str(), lbo.iterations,
              "geodesics", t_geodesics, "symmetry", t_symmetry);
  std::printf("geodesic throughput: %.0f sources/s on %d threads (%.0f sources/s per thread)\n", n / t_geodesics, threads,
              n / t_geodesics / threads);
  std::printf("eigensolve_seconds %.3f\n", t_eigen);
  (void)sym;
  return 0;
}
