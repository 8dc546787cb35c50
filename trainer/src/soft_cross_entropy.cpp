#include "soft_cross_entropy.hpp"

#include <ATen/Parallel.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace canomap::trainer {
namespace {

// exp(x) for x <= 0 without branches, so that the row loops vectorize: Cody-Waite reduction to
// |r| <= ln2/2 and Cephes' degree-5 polynomial for expf (about 1 ulp); inputs under -87 give
// exp(-87) = 1.6e-38, nothing next to the row's largest term, which is 1.
[[gnu::always_inline]] inline float expNonPositive(float x) {
  x = x < -87.0f ? -87.0f : x;
  constexpr float kRound = 12582912.0f;  // 1.5 * 2^23: adding and subtracting it rounds to an integer
  const float n = (x * 1.44269504088896341f + kRound) - kRound;
  const float r = (x - n * 0.693359375f) + n * 2.12194440e-4f;
  float p = 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  p = p * r * r + r + 1.0f;
  return p * std::bit_cast<float>((static_cast<int32_t>(n) + 127) << 23);
}

struct RowForward {
  float log_z = 0;         // logsumexp of the logits
  float log_z_target = 0;  // logsumexp of the target logits
  double loss = 0;         // -sum_j q_j log p_j
};

// Two passes over one row of N logits and targets (the row, 2 x 16 KB at N = 4096, stays in
// cache for the second): the maxima, then the sums of exponentials and q's weighted logits.
// One clone per instruction set, chosen at load time (the rest of canomap is built for x86-64).
[[gnu::target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")]] RowForward forwardRow(const float* logits, const float* targets,
                                                                                         float target_scale, int64_t n) {
  float max_l = -std::numeric_limits<float>::infinity(), max_t = -std::numeric_limits<float>::infinity();
#pragma omp simd reduction(max : max_l, max_t)
  for (int64_t j = 0; j < n; ++j) {
    max_l = logits[j] > max_l ? logits[j] : max_l;
    const float t = targets[j] * target_scale;
    max_t = t > max_t ? t : max_t;
  }
  float z = 0, z_target = 0, weighted = 0;
#pragma omp simd reduction(+ : z, z_target, weighted)
  for (int64_t j = 0; j < n; ++j) {
    z += expNonPositive(logits[j] - max_l);
    const float q = expNonPositive(targets[j] * target_scale - max_t);
    z_target += q;
    weighted += q * logits[j];
  }
  RowForward out;
  out.log_z = max_l + std::log(z);
  out.log_z_target = max_t + std::log(z_target);
  // sum_j q_j (log_z - l_j) with sum_j q_j = 1.
  out.loss = double(out.log_z) - double(weighted) / double(z_target);
  return out;
}

// d loss / d logits_j = scale (p_j - q_j).
[[gnu::target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")]] void backwardRow(const float* logits, const float* targets, float target_scale,
                                                                                    float log_z, float log_z_target, float scale, int64_t n,
                                                                                    float* grad) {
#pragma omp simd
  for (int64_t j = 0; j < n; ++j)
    grad[j] = scale * (expNonPositive(logits[j] - log_z) - expNonPositive(targets[j] * target_scale - log_z_target));
}

class SoftTargetCrossEntropy : public torch::autograd::Function<SoftTargetCrossEntropy> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& logits_in, const torch::Tensor& targets_in,
                               double target_scale) {
    const auto logits = logits_in.contiguous(), targets = targets_in.contiguous();
    const int64_t rows = logits.size(0), n = logits.size(1);
    auto log_z = torch::empty({rows, 2}, logits.options());
    std::vector<double> row_loss(static_cast<size_t>(rows));
    const float* l = logits.data_ptr<float>();
    const float* t = targets.data_ptr<float>();
    float* lz = log_z.data_ptr<float>();
    at::parallel_for(0, rows, 8, [&](int64_t begin, int64_t end) {
      for (int64_t i = begin; i < end; ++i) {
        const RowForward r = forwardRow(l + i * n, t + i * n, float(target_scale), n);
        lz[2 * i] = r.log_z, lz[2 * i + 1] = r.log_z_target;
        row_loss[size_t(i)] = r.loss;
      }
    });
    double sum = 0;  // in row order, whatever the threads: the same loss for the same inputs
    for (const double v : row_loss) sum += v;
    ctx->save_for_backward({logits, targets, log_z});
    ctx->saved_data["target_scale"] = target_scale;
    return torch::tensor(float(sum / double(std::max<int64_t>(1, rows))), logits.options());
  }

  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx, torch::autograd::tensor_list grad_outputs) {
    const auto saved = ctx->get_saved_variables();
    const auto& logits = saved[0];
    const auto& targets = saved[1];
    const auto& log_z = saved[2];
    const float target_scale = float(ctx->saved_data["target_scale"].toDouble());
    const int64_t rows = logits.size(0), n = logits.size(1);
    const float scale = grad_outputs[0].item<float>() / float(std::max<int64_t>(1, rows));
    auto grad = torch::empty_like(logits);
    const float* l = logits.data_ptr<float>();
    const float* t = targets.data_ptr<float>();
    const float* lz = log_z.data_ptr<float>();
    float* g = grad.data_ptr<float>();
    at::parallel_for(0, rows, 8, [&](int64_t begin, int64_t end) {
      for (int64_t i = begin; i < end; ++i) backwardRow(l + i * n, t + i * n, target_scale, lz[2 * i], lz[2 * i + 1], scale, n, g + i * n);
    });
    return {grad, torch::Tensor(), torch::Tensor()};
  }
};

}  // namespace

torch::Tensor softTargetCrossEntropy(const torch::Tensor& logits, const torch::Tensor& targets, double target_scale) {
  TORCH_CHECK(logits.dim() == 2 && logits.sizes() == targets.sizes(), "softTargetCrossEntropy: logits and targets must be [rows, N] alike");
  TORCH_CHECK(!targets.requires_grad(), "softTargetCrossEntropy: no gradient is taken with respect to the targets");
  const bool fused = logits.device().is_cpu() && targets.device().is_cpu() && logits.scalar_type() == torch::kFloat &&
                     targets.scalar_type() == torch::kFloat && logits.size(1) > 0;
  return fused ? SoftTargetCrossEntropy::apply(logits, targets, target_scale) : softTargetCrossEntropyTensorOps(logits, targets, target_scale);
}

torch::Tensor softTargetCrossEntropyTensorOps(const torch::Tensor& logits, const torch::Tensor& targets, double target_scale) {
  const auto q = torch::softmax(targets * target_scale, 1);
  return -(q * torch::log_softmax(logits, 1)).sum() / double(std::max<int64_t>(1, logits.size(0)));
}

}  // namespace canomap::trainer
