// The embedding loss of one model replica's step, forward and backward on one thread, at its
// size (P points x N = 4096 vertices x D = 16): the fused soft cross-entropy against the same
// loss in libtorch's tensor ops (log_softmax, softmax, product, sum), alternating, best of ROUNDS.
//   loss_bench [P] [N] [D] [ROUNDS]
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>

#include "canomap/core/threads.hpp"
#include "soft_cross_entropy.hpp"

int main(int argc, char** argv) {
  const int64_t P = argc > 1 ? std::atoll(argv[1]) : 1200, N = argc > 2 ? std::atoll(argv[2]) : 4096, D = argc > 3 ? std::atoll(argv[3]) : 16;
  const int rounds = argc > 4 ? std::atoi(argv[4]) : 20;
  canomap::keepLargeAllocations();  // as canomap's main does: without it every large tensor is page-faulted anew
  at::set_num_threads(1);
  torch::manual_seed(0);
  auto unit = [](const torch::Tensor& t) { return t / t.norm(2, 1, true); };
  const auto e0 = unit(torch::randn({P, D})), E0 = unit(torch::randn({N, D}));
  const auto G = torch::rand({P, N}) * 0.3;
  const double sigma_e = 0.1, sigma_g = 0.015;
  auto time_one = [&](bool fused) {
    auto e = e0.clone().requires_grad_(true), E = E0.clone().requires_grad_(true);
    const auto t0 = std::chrono::steady_clock::now();
    const auto logits = torch::mm(e * (2.0 / sigma_e), E.t());
    const auto loss = fused ? canomap::trainer::softTargetCrossEntropy(logits, G, -1.0 / sigma_g)
                            : canomap::trainer::softTargetCrossEntropyTensorOps(logits, G, -1.0 / sigma_g);
    loss.backward();
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  double best_ops = 1e9, best_fused = 1e9;
  for (int r = 0; r < rounds; ++r) {
    best_ops = std::min(best_ops, time_one(false));
    best_fused = std::min(best_fused, time_one(true));
  }
  std::printf("tensor_ops_ms %.2f\nfused_ms %.2f\n", best_ops * 1e3, best_fused * 1e3);
  std::printf("embedding loss (P %lld, N %lld, D %lld, one thread, mm and backward included): fused %.2f ms, %.2fx libtorch's ops (%.2f ms)\n",
              (long long)P, (long long)N, (long long)D, best_fused * 1e3, best_ops / best_fused, best_ops * 1e3);
}
