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

// Keeps freed buffers up to 32 MiB in the process instead of returning them to the kernel.
// libtorch allocates every intermediate tensor anew; glibc serves the large ones with fresh
// mmap'd (or re-grown) pages, so every training step paid a page fault per 4 KiB of them:
// `canomap train` on armadillo ran 32 steps in 30 s before and 90 after (2 cores).
// Also puts every thread's allocations in one arena (see threads.cpp). Call it before the
// process starts any thread: glibc keeps the arenas that threads already made, and hands them
// to new threads. `canomap fit` called it only at its training stage, after prepare and
// generate had run their threads, and trained at 28-33 images/s where a fresh process (its
// --resume) trains the same run at 46.
void keepLargeAllocations();

}  // namespace canomap
