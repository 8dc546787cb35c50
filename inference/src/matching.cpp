#include "matching.hpp"

#include <cblas.h>
#include <emmintrin.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "canomap/core/error.hpp"
#include "canomap/core/threads.hpp"

namespace canomap::inference {

namespace {

constexpr int64_t kQueryBlock = 64;    // queries per tile
constexpr int64_t kVertexBlock = 1024;  // vertices per tile: 64 x 1024 floats = 256 KiB, in L2

// Inserts (score, id) into the ascending list of K, dropping its last entry; equal scores keep
// the earlier (lower) id first.
inline void insertSorted(float* s, int32_t* id, int K, float score, int32_t vertex) {
  int pos = K - 1;
  while (pos > 0 && s[pos - 1] > score) {
    s[pos] = s[pos - 1];
    id[pos] = id[pos - 1];
    --pos;
  }
  s[pos] = score;
  id[pos] = vertex;
}

void checkArguments(int64_t P, int64_t N, int D, int K) {
  if (P < 0 || N <= 0 || D <= 0) throw Error("topKNearest: empty vertex set or dimension");
  if (K <= 0 || K > N) throw Error("topKNearest: K = " + std::to_string(K) + " must lie in [1, " + std::to_string(N) + "]");
}

}  // namespace

void topKNearest(const float* queries, int64_t P, const float* vertices, int64_t N, int D, int K, int32_t* index, float* distance) {
  checkArguments(P, N, D, K);
  if (P == 0) return;
  // |q - v|^2 = |q|^2 + (|v|^2 - 2 q.v): the bracket ranks the vertices of one query, and one
  // product of augmented rows [q, 1] . [-2 v, |v|^2] gives it without a pass over the tile.
  const int Da = D + 1;
  std::vector<float> augmented(size_t(N) * Da);
  for (int64_t j = 0; j < N; ++j) {
    const float* v = vertices + j * D;
    float* a = augmented.data() + j * Da;
    double n2 = 0;
    for (int d = 0; d < D; ++d) a[d] = -2.f * v[d], n2 += double(v[d]) * v[d];
    a[D] = float(n2);
  }
  ScopedBlasThreads one_blas_thread(1);  // the tiles run on our threads
  const int64_t blocks = (P + kQueryBlock - 1) / kQueryBlock;
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, blocks), [&](const tbb::blocked_range<int64_t>& range) {
    std::vector<float> q(size_t(kQueryBlock) * Da), tile(size_t(kQueryBlock) * kVertexBlock);
    std::vector<float> best(size_t(kQueryBlock) * K);
    std::vector<int32_t> best_id(size_t(kQueryBlock) * K);
    for (int64_t b = range.begin(); b != range.end(); ++b) {
      const int64_t q0 = b * kQueryBlock, m = std::min(kQueryBlock, P - q0);
      for (int64_t r = 0; r < m; ++r) {
        std::copy_n(queries + (q0 + r) * D, D, q.data() + r * Da);
        q[size_t(r * Da + D)] = 1.f;
      }
      std::fill(best.begin(), best.end(), std::numeric_limits<float>::infinity());
      std::fill(best_id.begin(), best_id.end(), -1);
      for (int64_t v0 = 0; v0 < N; v0 += kVertexBlock) {
        const int64_t n = std::min(kVertexBlock, N - v0);
        cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, int(m), int(n), Da, 1.f, q.data(), Da, augmented.data() + v0 * Da, Da, 0.f,
                    tile.data(), int(n));
        for (int64_t r = 0; r < m; ++r) {
          const float* s = tile.data() + r * n;
          float* bs = best.data() + r * K;
          int32_t* bi = best_id.data() + r * K;
          float threshold = bs[K - 1];
          __m128 t4 = _mm_set1_ps(threshold);
          int64_t j = 0;
          for (; j + 4 <= n; j += 4) {
            int mask = _mm_movemask_ps(_mm_cmplt_ps(_mm_loadu_ps(s + j), t4));
            while (mask) {
              const int bit = __builtin_ctz(unsigned(mask));
              mask &= mask - 1;
              if (s[j + bit] < threshold) {
                insertSorted(bs, bi, K, s[j + bit], int32_t(v0 + j + bit));
                threshold = bs[K - 1];
              }
            }
            t4 = _mm_set1_ps(threshold);
          }
          for (; j < n; ++j)
            if (s[j] < threshold) {
              insertSorted(bs, bi, K, s[j], int32_t(v0 + j));
              threshold = bs[K - 1];
            }
        }
      }
      for (int64_t r = 0; r < m; ++r) {
        const float* qr = queries + (q0 + r) * D;
        float q2 = 0;
        for (int d = 0; d < D; ++d) q2 += qr[d] * qr[d];
        for (int k = 0; k < K; ++k) {
          index[(q0 + r) * K + k] = best_id[size_t(r * K + k)];
          distance[(q0 + r) * K + k] = std::sqrt(std::max(0.f, best[size_t(r * K + k)] + q2));
        }
      }
    }
  });
}

void topKNearestReference(const float* queries, int64_t P, const float* vertices, int64_t N, int D, int K, int32_t* index, float* distance) {
  checkArguments(P, N, D, K);
  std::vector<double> d2(static_cast<size_t>(N));
  std::vector<int32_t> order(static_cast<size_t>(N));
  for (int64_t i = 0; i < P; ++i) {
    for (int64_t j = 0; j < N; ++j) {
      double s = 0;
      for (int d = 0; d < D; ++d) {
        const double e = double(queries[i * D + d]) - vertices[j * D + d];
        s += e * e;
      }
      d2[size_t(j)] = s;
    }
    std::iota(order.begin(), order.end(), 0);
    std::partial_sort(order.begin(), order.begin() + K, order.end(),
                      [&](int32_t a, int32_t b) { return d2[size_t(a)] < d2[size_t(b)] || (d2[size_t(a)] == d2[size_t(b)] && a < b); });
    for (int k = 0; k < K; ++k) {
      index[i * K + k] = order[size_t(k)];
      distance[i * K + k] = float(std::sqrt(d2[size_t(order[size_t(k)])]));
    }
  }
}

}  // namespace canomap::inference
