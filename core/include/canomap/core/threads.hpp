// Thread counts: one place that decides how many cores a stage uses.
#pragma once

namespace canomap {

// Number of worker threads to use when the user did not say: the hardware concurrency.
int defaultThreadCount();

// Sets the BLAS (OpenBLAS) thread count for this scope when the loaded BLAS supports it, and
// restores it afterwards. Used where we parallelise over our own threads.
class ScopedBlasThreads {
 public:
  explicit ScopedBlasThreads(int n);
  ~ScopedBlasThreads();
  ScopedBlasThreads(const ScopedBlasThreads&) = delete;
  ScopedBlasThreads& operator=(const ScopedBlasThreads&) = delete;

 private:
  int previous_ = -1;
};

}  // namespace canomap
