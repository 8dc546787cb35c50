// Geodesic distances by the heat method (Crane, Weischedel & Wardetzky 2013) on the intrinsic
// Delaunay Laplacian: one heat solve, one normalised gradient, one Poisson solve per source.
// Both Cholesky factorizations are done once per solver and reused for every batch of sources.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <memory>
#include <vector>

#include "canomap/prepare/laplacian.hpp"
#include "canomap/core/npy.hpp"

namespace canomap {

struct HeatGeodesicOptions {
  double time_factor = 1.0;  // heat time t = time_factor * h^2, h = mean edge length
};

// Factors once, solves many. Not thread-safe: use one solver per thread.
class HeatGeodesicSolver {
 public:
  explicit HeatGeodesicSolver(const Laplacian& laplacian, const HeatGeodesicOptions& options = {});
  ~HeatGeodesicSolver();
  HeatGeodesicSolver(const HeatGeodesicSolver&) = delete;
  HeatGeodesicSolver& operator=(const HeatGeodesicSolver&) = delete;

  // N x B: column j holds the distances (m) from sources[j] to every vertex; +infinity for
  // vertices in another connected component.
  Eigen::MatrixXd distances(const std::vector<int>& sources) const;
  double heatTime() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// One source, one call.
Eigen::VectorXd heatGeodesics(const Vertices& vertices, const Faces& faces, int source);

struct AllPairsOptions {
  int threads = 0;          // 0: all cores
  int batch_size = 128;     // sources per solve (dense right-hand sides)
  bool symmetrize = true;   // D = (D + D^T) / 2: the heat method is not exactly symmetric
  bool show_progress = true;
  HeatGeodesicOptions heat;
};

// Fills an N x N float16 matrix in metres (row s = distances from s). `batch_done` (may be
// empty) marks finished batches of a previous run to skip, and is updated as batches finish;
// `on_batch_done` is called after each batch's rows are written (for resume bookkeeping).
// Throws canomap::Interrupted on Ctrl-C with finished batches intact.
void allPairsGeodesics(const Laplacian& laplacian, MappedNpy& out, std::vector<uint8_t>& batch_done,
                       const AllPairsOptions& options = {},
                       const std::function<void(int batch)>& on_batch_done = {});
int geodesicBatchCount(int64_t vertex_count, int batch_size);

}  // namespace canomap
