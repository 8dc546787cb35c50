#include "canomap/prepare/geodesics.hpp"

#include <Eigen/CholmodSupport>

#include <atomic>
#include <cmath>
#include <exception>
#include <limits>
#include <mutex>
#include <thread>

#include "canomap/core/error.hpp"
#include "canomap/core/progress.hpp"
#include "canomap/core/threads.hpp"

namespace canomap {

using SparseMatrix = Eigen::SparseMatrix<double>;
using Cholesky = Eigen::CholmodSupernodalLLT<SparseMatrix, Eigen::Lower>;

struct HeatGeodesicSolver::Impl {
  double t = 0;
  Faces faces;
  Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor> gradient;  // per face: grad of each hat function (2D)
  Eigen::VectorXd area;
  Components components;
  Cholesky heat;     // M + t L
  Cholesky poisson;  // L + eps M (L is singular; eps only adds a constant, removed by the shift)
};

HeatGeodesicSolver::HeatGeodesicSolver(const Laplacian& lap, const HeatGeodesicOptions& options) : impl_(std::make_unique<Impl>()) {
  Impl& s = *impl_;
  const Eigen::Index n = lap.vertexCount();
  s.t = options.time_factor * lap.mean_edge_length * lap.mean_edge_length;
  s.faces = lap.faces;
  s.components = connectedComponents(n, lap.faces);
  const Eigen::Index nf = lap.faces.rows();
  s.gradient.resize(nf, 6);
  s.area.resize(nf);
  for (Eigen::Index f = 0; f < nf; ++f) {
    const double l0 = lap.edge_lengths(f, 0), l1 = lap.edge_lengths(f, 1), l2 = lap.edge_lengths(f, 2);
    // Corner 0 at the origin, corner 1 on +x, corner 2 above: the face in its own plane.
    const Eigen::Vector2d p0(0, 0), p1(l0, 0);
    const double x = l0 > 0 ? (l0 * l0 + l2 * l2 - l1 * l1) / (2 * l0) : 0;
    const Eigen::Vector2d p2(x, std::sqrt(std::max(0.0, l2 * l2 - x * x)));
    const double a = 0.5 * l0 * p2.y();
    s.area[f] = a;
    const Eigen::Vector2d opposite[3] = {p2 - p1, p0 - p2, p1 - p0};
    for (int c = 0; c < 3; ++c) {
      const Eigen::Vector2d g = a > 0 ? Eigen::Vector2d(Eigen::Vector2d(-opposite[c].y(), opposite[c].x()) / (2 * a)) : Eigen::Vector2d(0, 0);
      s.gradient(f, 2 * c) = g.x();
      s.gradient(f, 2 * c + 1) = g.y();
    }
  }
  const SparseMatrix mass = lap.massMatrix();
  const SparseMatrix heat = mass + s.t * lap.stiffness;
  s.heat.compute(heat);
  if (s.heat.info() != Eigen::Success) throw Error("heat method: M + tL is not positive definite (broken mesh?)");
  const double eps = 1e-10 * lap.stiffness.diagonal().sum() / lap.mass.sum();
  const SparseMatrix poisson = lap.stiffness + eps * mass;
  s.poisson.compute(poisson);
  if (s.poisson.info() != Eigen::Success) throw Error("heat method: the Poisson system is not positive definite (broken mesh?)");
}

HeatGeodesicSolver::~HeatGeodesicSolver() = default;

double HeatGeodesicSolver::heatTime() const { return impl_->t; }

Eigen::MatrixXd HeatGeodesicSolver::distances(const std::vector<int>& sources) const {
  const Impl& s = *impl_;
  const Eigen::Index n = s.components.label.size(), nb = static_cast<Eigen::Index>(sources.size());
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(n, nb);
  for (Eigen::Index j = 0; j < nb; ++j) {
    if (sources[j] < 0 || sources[j] >= n) throw Error("heat method: source vertex " + std::to_string(sources[j]) + " out of range");
    rhs(sources[j], j) = 1.0;
  }
  const Eigen::MatrixXd u = s.heat.solve(rhs);
  // Integrated divergence of X = -grad u / |grad u|: b_i = sum_f area_f (grad phi_i . X_f).
  Eigen::MatrixXd div = Eigen::MatrixXd::Zero(n, nb);
  const Eigen::Index nf = s.faces.rows();
  for (Eigen::Index j = 0; j < nb; ++j) {
    const double* uj = u.col(j).data();
    double* bj = div.col(j).data();
    for (Eigen::Index f = 0; f < nf; ++f) {
      const int v0 = s.faces(f, 0), v1 = s.faces(f, 1), v2 = s.faces(f, 2);
      const double* g = s.gradient.row(f).data();
      const double gx = uj[v0] * g[0] + uj[v1] * g[2] + uj[v2] * g[4];
      const double gy = uj[v0] * g[1] + uj[v1] * g[3] + uj[v2] * g[5];
      const double norm = std::hypot(gx, gy);
      if (!(norm > 0)) continue;
      const double xx = -gx / norm * s.area[f], xy = -gy / norm * s.area[f];
      bj[v0] += g[0] * xx + g[1] * xy;
      bj[v1] += g[2] * xx + g[3] * xy;
      bj[v2] += g[4] * xx + g[5] * xy;
    }
  }
  Eigen::MatrixXd phi = s.poisson.solve(div);
  constexpr double inf = std::numeric_limits<double>::infinity();
  for (Eigen::Index j = 0; j < nb; ++j) {
    const int src = sources[j];
    const int comp = s.components.label[src];
    const double shift = phi(src, j);
    for (Eigen::Index i = 0; i < n; ++i)
      phi(i, j) = s.components.label[i] == comp ? std::max(0.0, phi(i, j) - shift) : inf;
  }
  return phi;
}

Eigen::VectorXd heatGeodesics(const Vertices& vertices, const Faces& faces, int source) {
  const HeatGeodesicSolver solver(buildLaplacian(vertices, faces));
  return solver.distances({source}).col(0);
}

int geodesicBatchCount(int64_t vertex_count, int batch_size) {
  return static_cast<int>((vertex_count + batch_size - 1) / batch_size);
}

namespace {

void symmetrizeInPlace(_Float16* d, int64_t n, int threads) {
  constexpr int64_t tile = 256;
  const int64_t tiles = (n + tile - 1) / tile;
  std::atomic<int64_t> next{0};
  auto work = [&] {
    for (int64_t ti; (ti = next.fetch_add(1)) < tiles;) {
      for (int64_t tj = ti; tj < tiles; ++tj) {
        const int64_t i0 = ti * tile, i1 = std::min(n, i0 + tile), j0 = tj * tile, j1 = std::min(n, j0 + tile);
        for (int64_t i = i0; i < i1; ++i)
          for (int64_t j = std::max(j0, i + 1); j < j1; ++j) {
            const float m = 0.5f * (static_cast<float>(d[i * n + j]) + static_cast<float>(d[j * n + i]));
            d[i * n + j] = d[j * n + i] = static_cast<_Float16>(m);
          }
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) pool.emplace_back(work);
  for (auto& th : pool) th.join();
  for (int64_t i = 0; i < n; ++i) d[i * n + i] = static_cast<_Float16>(0.f);
}

}  // namespace

void allPairsGeodesics(const Laplacian& lap, MappedNpy& out, std::vector<uint8_t>& batch_done, const AllPairsOptions& options,
                       const std::function<void(int)>& on_batch_done) {
  const int64_t n = lap.vertexCount();
  if (out.info().dtype != DType::Float16 || out.info().shape != std::vector<int64_t>{n, n})
    throw Error("geodesics: output must be an N x N float16 array");
  const int batches = geodesicBatchCount(n, options.batch_size);
  batch_done.resize(batches, 0);
  const int threads = std::max(1, std::min(options.threads > 0 ? options.threads : defaultThreadCount(), batches));
  int64_t already = 0;
  for (int b = 0; b < batches; ++b)
    if (batch_done[b]) already += std::min<int64_t>(options.batch_size, n - int64_t(b) * options.batch_size);

  ProgressBar bar("geodesics", n, "sources", options.show_progress);
  bar.advance(already);
  std::atomic<int> next{0};
  std::exception_ptr error;
  std::mutex mutex;
  _Float16* d = out.as<_Float16>();
  const ScopedBlasThreads one_blas_thread_each(1);  // we parallelise over batches instead
  auto work = [&] {
    try {
      std::unique_ptr<HeatGeodesicSolver> solver;
      for (int b; (b = next.fetch_add(1)) < batches;) {
        if (batch_done[b]) continue;
        if (interruptRequested()) return;
        if (!solver) solver = std::make_unique<HeatGeodesicSolver>(lap, options.heat);
        std::vector<int> sources;
        for (int64_t s = int64_t(b) * options.batch_size; s < std::min<int64_t>(n, int64_t(b + 1) * options.batch_size); ++s)
          sources.push_back(static_cast<int>(s));
        const Eigen::MatrixXd dist = solver->distances(sources);
        for (size_t j = 0; j < sources.size(); ++j) {
          _Float16* row = d + int64_t(sources[j]) * n;
          const double* col = dist.col(static_cast<Eigen::Index>(j)).data();
          for (int64_t i = 0; i < n; ++i) row[i] = static_cast<_Float16>(col[i]);
        }
        {
          std::lock_guard lock(mutex);
          batch_done[b] = 1;
          if (on_batch_done) on_batch_done(b);
        }
        bar.advance(static_cast<int64_t>(sources.size()));
      }
    } catch (...) {
      std::lock_guard lock(mutex);
      if (!error) error = std::current_exception();
      next = batches;
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) pool.emplace_back(work);
  for (auto& th : pool) th.join();
  if (error) std::rethrow_exception(error);
  throwIfInterrupted();
  bar.finish();
  if (options.symmetrize) symmetrizeInPlace(d, n, threads);
}

}  // namespace canomap
