// Step 1 of Algorithm 1 at the size: 20K foreground pixels against a 25K-vertex mesh,
// D = 16. Times our fused top-K against a plain BLAS GEMM of the same shape (which only writes
// the [P, N] products, 2 GB), alternating, and writes the inputs as .npy so that
// run_matching_bench.sh times NumPy on the same data.
//   matching_bench OUT_DIR [P N D K ROUNDS]
#include <cblas.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "canomap/core/npy.hpp"
#include "canomap/core/threads.hpp"
#include "matching.hpp"

namespace {
std::vector<float> unitRows(int64_t n, int d, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> g(0, 1);
  std::vector<float> v(static_cast<size_t>(n * d));
  for (int64_t i = 0; i < n; ++i) {
    float s = 0;
    for (int k = 0; k < d; ++k) s += (v[size_t(i * d + k)] = g(rng)) * v[size_t(i * d + k)];
    for (int k = 0; k < d; ++k) v[size_t(i * d + k)] /= std::sqrt(s);
  }
  return v;
}
double seconds(std::chrono::steady_clock::time_point t0) { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); }
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: matching_bench OUT_DIR [P N D K ROUNDS]\n");
    return 2;
  }
  const std::string out = argv[1];
  const int64_t P = argc > 2 ? std::stoll(argv[2]) : 20000, N = argc > 3 ? std::stoll(argv[3]) : 25000;
  const int D = argc > 4 ? std::stoi(argv[4]) : 16, K = argc > 5 ? std::stoi(argv[5]) : 5, rounds = argc > 6 ? std::stoi(argv[6]) : 3;
  const auto q = unitRows(P, D, 1), v = unitRows(N, D, 2);
  canomap::writeNpy(out + "/queries.npy", canomap::DType::Float32, {P, D}, q.data());
  canomap::writeNpy(out + "/vertices.npy", canomap::DType::Float32, {N, D}, v.data());
  std::vector<int32_t> idx(static_cast<size_t>(P * K));
  std::vector<float> dist(static_cast<size_t>(P * K));
  std::vector<float> products(static_cast<size_t>(P * N));
  const int threads = canomap::defaultThreadCount();
  double best_ours = 1e300, best_gemm = 1e300;
  for (int r = 0; r < rounds; ++r) {
    auto t0 = std::chrono::steady_clock::now();
    canomap::inference::topKNearest(q.data(), P, v.data(), N, D, K, idx.data(), dist.data());
    const double ours = seconds(t0);
    t0 = std::chrono::steady_clock::now();
    {
      canomap::ScopedBlasThreads blas(threads);
      cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, int(P), int(N), D, 1.f, q.data(), D, v.data(), D, 0.f, products.data(), int(N));
    }
    const double gemm = seconds(t0);
    std::printf("round %d: fused top-%d %.3f s, BLAS GEMM [%lld x %lld x %d] %.3f s (%d threads)\n", r + 1, K, ours, (long long)P, (long long)N, D, gemm,
                threads);
    best_ours = std::min(best_ours, ours), best_gemm = std::min(best_gemm, gemm);
  }
  canomap::writeNpy(out + "/ours_index.npy", canomap::DType::Int32, {P, K}, idx.data());
  std::printf("ours_seconds %.4f\ngemm_seconds %.4f\n", best_ours, best_gemm);
  return 0;
}
