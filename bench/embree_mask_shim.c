// LD_PRELOAD shim for benchmarking Open3D's RaycastingScene against Debian's Embree: Debian builds
// Embree with ray masks, Open3D 0.16 leaves every ray's mask at 0, and so nothing is ever hit.
// This sets mask = 0xFFFFFFFF on the rays of rtcIntersect1M / rtcOccluded1M, then calls Embree.
#define _GNU_SOURCE
#include <dlfcn.h>
#include <embree3/rtcore.h>
#include <stddef.h>

// Python loads Open3D (and Embree with it) RTLD_LOCAL, where RTLD_NEXT cannot see it.
static void* realSymbol(const char* name) {
  void* f = dlsym(RTLD_NEXT, name);
  if (!f) {
    void* lib = dlopen("libembree3.so.3", RTLD_NOW | RTLD_NOLOAD);
    if (!lib) lib = dlopen("libembree3.so.3", RTLD_NOW);
    if (lib) f = dlsym(lib, name);
  }
  return f;
}

void rtcIntersect1M(RTCScene scene, struct RTCIntersectContext* context, struct RTCRayHit* rays, unsigned int M, size_t byteStride) {
  static void (*real)(RTCScene, struct RTCIntersectContext*, struct RTCRayHit*, unsigned int, size_t) = NULL;
  if (!real) real = realSymbol("rtcIntersect1M");
  for (unsigned int i = 0; i < M; ++i) ((struct RTCRayHit*)((char*)rays + i * byteStride))->ray.mask = 0xFFFFFFFFu;
  real(scene, context, rays, M, byteStride);
}

void rtcOccluded1M(RTCScene scene, struct RTCIntersectContext* context, struct RTCRay* rays, unsigned int M, size_t byteStride) {
  static void (*real)(RTCScene, struct RTCIntersectContext*, struct RTCRay*, unsigned int, size_t) = NULL;
  if (!real) real = realSymbol("rtcOccluded1M");
  for (unsigned int i = 0; i < M; ++i) ((struct RTCRay*)((char*)rays + i * byteStride))->mask = 0xFFFFFFFFu;
  real(scene, context, rays, M, byteStride);
}
