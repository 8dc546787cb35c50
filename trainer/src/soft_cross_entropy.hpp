// Cross-entropy against soft targets, fused for the embedding loss: its [P, N] logits (N = 4096
// vertices per step) are the largest tensors of a training step after the network's.
#pragma once

#include <torch/torch.h>

namespace canomap::trainer {

// mean over rows i of -sum_j softmax(target_scale * targets)_ij log_softmax(logits)_ij, with
// logits and targets [rows, N] and no gradient to the targets. On the CPU in float32 one pass per
// row forward and one backward (instead of a dozen tensor passes); elsewhere the same in tensor ops.
torch::Tensor softTargetCrossEntropy(const torch::Tensor& logits, const torch::Tensor& targets, double target_scale);
// The same loss in libtorch's tensor ops (softmax, log_softmax, product, sum): what runs where the
// fused function does not, and the baseline of its test and of bench/loss_bench.
torch::Tensor softTargetCrossEntropyTensorOps(const torch::Tensor& logits, const torch::Tensor& targets, double target_scale);

}  // namespace canomap::trainer
