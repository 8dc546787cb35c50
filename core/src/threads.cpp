#include "canomap/core/threads.hpp"

#include <dlfcn.h>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include <algorithm>
#include <thread>

namespace canomap {

int defaultThreadCount() { return std::max(1u, std::thread::hardware_concurrency()); }

namespace {
// OpenBLAS is reached through the libblas.so.3 alternative, so its extension functions may or
// may not exist at run time: look them up instead of linking against them.
using SetThreads = void (*)(int);
using GetThreads = int (*)();
SetThreads openblasSet() { return reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads")); }
GetThreads openblasGet() { return reinterpret_cast<GetThreads>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads")); }
}  // namespace

ScopedBlasThreads::ScopedBlasThreads(int n) {
  if (auto get = openblasGet()) previous_ = get();
  if (auto set = openblasSet()) set(n);
}

ScopedBlasThreads::~ScopedBlasThreads() {
  if (previous_ > 0)
    if (auto set = openblasSet()) set(previous_);
}

void keepLargeAllocations() {
#if defined(__GLIBC__)
  // 32 MiB is the largest mmap threshold glibc accepts on 64-bit; a fixed threshold also stops
  // glibc's dynamic one, and a high trim threshold keeps the heap's top from being released.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  // One arena for all threads: other threads' arenas are mmap'd heaps that glibc unmaps as they
  // empty, so a second thread allocating tensors faulted its pages in anew at every step (two
  // model replicas of `train` on armadillo: 20.3 and 14.1 images/s with per-thread arenas,
  // 33.7 and 30.5 with one; one replica 22.8 and 24.7).
  mallopt(M_ARENA_MAX, 1);
#endif
}

}  // namespace canomap
