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
#endif
}

}  // namespace canomap
