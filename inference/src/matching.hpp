// Step 1 of Algorithm 1: for every pixel embedding, its K nearest vertex embeddings.
#pragma once

#include <cstdint>
#include <vector>

namespace canomap::inference {

// The K nearest rows of `vertices` [N, D] to each row of `queries` [P, D] in Euclidean distance,
// nearest first: index [P, K] and distance [P, K]. Fused: the [P, N] distances are computed tile
// by tile (a BLAS product of 64 queries by 2,048 vertices, kept in cache) and reduced to the
// running top K at once, never written out; tiles of queries run in parallel.
// K <= N; ties keep the lower vertex id.
void topKNearest(const float* queries, int64_t P, const float* vertices, int64_t N, int D, int K, int32_t* index, float* distance);

// The same by the obvious method (every distance, then a partial sort): the tests' reference.
void topKNearestReference(const float* queries, int64_t P, const float* vertices, int64_t N, int D, int K, int32_t* index, float* distance);

}  // namespace canomap::inference
