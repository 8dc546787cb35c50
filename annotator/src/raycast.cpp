#include "canomap/annotator/raycast.hpp"

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/blocked_range2d.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <cmath>
#include <limits>
#include <string>

#include "canomap/core/error.hpp"
#include "canomap/core/threads.hpp"

namespace canomap {

struct RayCaster::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  int meshes = 0;
  bool committed = false;
  std::unique_ptr<tbb::task_arena> arena;
};

namespace {

void throwOnDeviceError(RTCDevice device, const char* what) {
  const RTCError e = rtcGetDeviceError(device);
  if (e != RTC_ERROR_NONE) throw Error(std::string("Embree error ") + std::to_string(int(e)) + " in " + what);
}

constexpr int kTile = 4;  // 4 x 4 pixels = one rtcIntersect16 packet

// Calls f(packet, valid, count) for every 4x4 tile of `rect`, with rays through sample
// offsets (ox, oy) from the pixel centres (0, 0 = the centres), in parallel.
template <typename PerTile>
void forEachTile(const Pose& T_world_cam, const CameraIntrinsics& cam, const PixelRect& rect, uint32_t ray_mask, double ox, double oy,
                 PerTile per_tile) {
  const int tiles_x = (rect.width + kTile - 1) / kTile, tiles_y = (rect.height + kTile - 1) / kTile;
  const Eigen::Matrix3d R = T_world_cam.linear();
  const Eigen::Vector3d o = T_world_cam.translation();
  tbb::parallel_for(tbb::blocked_range2d<int>(0, tiles_y, 0, tiles_x), [&](const tbb::blocked_range2d<int>& r) {
    alignas(64) RTCRayHit16 packet;
    alignas(64) int valid[16];
    for (int ty = r.rows().begin(); ty != r.rows().end(); ++ty)
      for (int tx = r.cols().begin(); tx != r.cols().end(); ++tx) {
        for (int i = 0; i < 16; ++i) {
          const int px = rect.x + tx * kTile + i % kTile, py = rect.y + ty * kTile + i / kTile;
          valid[i] = (px < rect.x + rect.width && py < rect.y + rect.height) ? -1 : 0;
          const Eigen::Vector3d d = R * cam.rayDirection(px + ox, py + oy);  // camera z = 1: t is the z-depth
          packet.ray.org_x[i] = float(o.x());
          packet.ray.org_y[i] = float(o.y());
          packet.ray.org_z[i] = float(o.z());
          packet.ray.dir_x[i] = float(d.x());
          packet.ray.dir_y[i] = float(d.y());
          packet.ray.dir_z[i] = float(d.z());
          packet.ray.tnear[i] = 0.f;
          packet.ray.tfar[i] = std::numeric_limits<float>::infinity();
          packet.ray.time[i] = 0.f;
          packet.ray.mask[i] = ray_mask;  // Debian's Embree is built with ray masks: 0 would hit nothing
          packet.ray.id[i] = unsigned(i);
          packet.ray.flags[i] = 0;
          packet.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
          packet.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
        }
        per_tile(packet, valid, tx, ty);
      }
  });
}

}  // namespace

SilhouetteWindow silhouetteWindow(const CameraIntrinsics& cam, const Vertices& vertices, const Pose& T_cam_vertices, int limit) {
  SilhouetteWindow w;
  w.rect = {-limit, -limit, cam.width + 2 * limit, cam.height + 2 * limit};
  double u0 = 1e18, v0 = 1e18, u1 = -1e18, v1 = -1e18;
  for (Eigen::Index i = 0; i < vertices.rows(); ++i) {
    const Eigen::Vector3d p = T_cam_vertices * Eigen::Vector3d(vertices.row(i).transpose());
    if (p.z() <= 1e-4) {
      w.behind = true;
      return w;
    }
    const Eigen::Vector2d uv = cam.project(p);
    u0 = std::min(u0, uv.x()), v0 = std::min(v0, uv.y()), u1 = std::max(u1, uv.x()), v1 = std::max(v1, uv.y());
  }
  w.rect.x = std::max(-limit, int(std::floor(u0)) - 1);
  w.rect.y = std::max(-limit, int(std::floor(v0)) - 1);
  w.rect.width = std::max(0, std::min(cam.width + limit, int(std::ceil(u1)) + 2) - w.rect.x);
  w.rect.height = std::max(0, std::min(cam.height + limit, int(std::ceil(v1)) + 2) - w.rect.y);
  return w;
}

RayCaster::RayCaster(int threads) : impl_(std::make_unique<Impl>()) {
  const int n = threads > 0 ? threads : defaultThreadCount();
  const std::string config = "threads=" + std::to_string(n);
  impl_->device = rtcNewDevice(config.c_str());
  if (!impl_->device) throw Error("cannot create an Embree device");
  impl_->scene = rtcNewScene(impl_->device);
  rtcSetSceneFlags(impl_->scene, RTC_SCENE_FLAG_NONE);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_MEDIUM);
  impl_->arena = std::make_unique<tbb::task_arena>(n);
}

RayCaster::~RayCaster() {
  if (impl_->scene) rtcReleaseScene(impl_->scene);
  if (impl_->device) rtcReleaseDevice(impl_->device);
}

int RayCaster::meshCount() const { return impl_->meshes; }

int RayCaster::addMesh(const Vertices& vertices, const Faces& faces, const Pose& T_world_mesh, uint32_t group_mask) {
  if (impl_->committed) throw Error("RayCaster::addMesh after commit");
  RTCGeometry geom = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                                                        size_t(vertices.rows())));
  auto* f = static_cast<uint32_t*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), size_t(faces.rows())));
  throwOnDeviceError(impl_->device, "addMesh (buffers)");
  const Eigen::Matrix3d R = T_world_mesh.linear();
  const Eigen::Vector3d t = T_world_mesh.translation();
  for (Eigen::Index i = 0; i < vertices.rows(); ++i) {
    const Eigen::Vector3d p = R * vertices.row(i).transpose() + t;
    v[3 * i] = float(p.x());
    v[3 * i + 1] = float(p.y());
    v[3 * i + 2] = float(p.z());
  }
  for (Eigen::Index i = 0; i < faces.rows(); ++i)
    for (int c = 0; c < 3; ++c) f[3 * i + c] = uint32_t(faces(i, c));
  rtcSetGeometryMask(geom, group_mask);
  rtcCommitGeometry(geom);
  const unsigned id = rtcAttachGeometry(impl_->scene, geom);
  rtcReleaseGeometry(geom);
  throwOnDeviceError(impl_->device, "addMesh");
  impl_->meshes = int(id) + 1;
  return int(id);
}

void RayCaster::commit() {
  impl_->arena->execute([&] { rtcCommitScene(impl_->scene); });
  throwOnDeviceError(impl_->device, "commit");
  impl_->committed = true;
}

PixelHits RayCaster::cast(const CameraIntrinsics& camera, const Pose& T_world_cam, PixelRect rect, uint32_t ray_mask) const {
  if (!impl_->committed) throw Error("RayCaster::cast before commit");
  PixelHits hits;
  hits.rect = rect;
  const size_t n = size_t(rect.width) * rect.height;
  hits.mesh.assign(n, -1);
  hits.triangle.assign(n, -1);
  hits.u.assign(n, 0.f);
  hits.v.assign(n, 0.f);
  hits.depth.assign(n, 0.f);
  impl_->arena->execute([&] {
    forEachTile(T_world_cam, camera, rect, ray_mask, 0.0, 0.0, [&](RTCRayHit16& packet, const int* valid, int tx, int ty) {
      RTCIntersectContext context;
      rtcInitIntersectContext(&context);
      context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
      rtcIntersect16(valid, impl_->scene, &context, &packet);
      for (int i = 0; i < 16; ++i) {
        if (!valid[i] || packet.hit.geomID[i] == RTC_INVALID_GEOMETRY_ID) continue;
        const int px = tx * kTile + i % kTile, py = ty * kTile + i / kTile;
        const size_t k = size_t(py) * rect.width + px;
        hits.mesh[k] = int32_t(packet.hit.geomID[i]);
        hits.triangle[k] = int32_t(packet.hit.primID[i]);
        hits.u[k] = packet.hit.u[i];
        hits.v[k] = packet.hit.v[i];
        hits.depth[k] = packet.ray.tfar[i];
      }
    });
  });
  return hits;
}

std::vector<std::pair<int32_t, float>> RayCaster::castPoints(const CameraIntrinsics& camera, const Pose& T_world_cam,
                                                             const std::vector<Eigen::Vector2d>& points, uint32_t ray_mask) const {
  if (!impl_->committed) throw Error("RayCaster::castPoints before commit");
  std::vector<std::pair<int32_t, float>> out(points.size(), {-1, 0.f});
  const Eigen::Matrix3d R = T_world_cam.linear();
  const Eigen::Vector3d o = T_world_cam.translation();
  impl_->arena->execute([&] {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, points.size(), 256), [&](const tbb::blocked_range<size_t>& r) {
      RTCIntersectContext context;
      rtcInitIntersectContext(&context);
      for (size_t i = r.begin(); i != r.end(); ++i) {
        const Eigen::Vector3d d = R * camera.rayDirection(points[i].x(), points[i].y());
        RTCRayHit rh;
        rh.ray.org_x = float(o.x()), rh.ray.org_y = float(o.y()), rh.ray.org_z = float(o.z());
        rh.ray.dir_x = float(d.x()), rh.ray.dir_y = float(d.y()), rh.ray.dir_z = float(d.z());
        rh.ray.tnear = 0.f;
        rh.ray.tfar = std::numeric_limits<float>::infinity();
        rh.ray.time = 0.f;
        rh.ray.mask = ray_mask;
        rh.ray.id = 0;
        rh.ray.flags = 0;
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
        rtcIntersect1(impl_->scene, &context, &rh);
        if (rh.hit.geomID != RTC_INVALID_GEOMETRY_ID) out[i] = {int32_t(rh.hit.geomID), rh.ray.tfar};
      }
    });
  });
  return out;
}

std::vector<float> RayCaster::coverage(const CameraIntrinsics& camera, const Pose& T_world_cam, PixelRect rect, int mesh, int samples_per_axis,
                                       uint32_t ray_mask) const {
  if (!impl_->committed) throw Error("RayCaster::coverage before commit");
  const int s = std::max(1, samples_per_axis);
  std::vector<float> fraction(size_t(rect.width) * rect.height, 0.f);
  const float weight = 1.f / float(s * s);
  impl_->arena->execute([&] {
    for (int sy = 0; sy < s; ++sy)
      for (int sx = 0; sx < s; ++sx) {
        const double ox = (sx + 0.5) / s - 0.5, oy = (sy + 0.5) / s - 0.5;
        forEachTile(T_world_cam, camera, rect, ray_mask, ox, oy, [&](RTCRayHit16& packet, const int* valid, int tx, int ty) {
          RTCIntersectContext context;
          rtcInitIntersectContext(&context);
          context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
          rtcIntersect16(valid, impl_->scene, &context, &packet);
          for (int i = 0; i < 16; ++i)
            if (valid[i] && packet.hit.geomID[i] == unsigned(mesh))
              fraction[size_t(ty * kTile + i / kTile) * rect.width + tx * kTile + i % kTile] += weight;
        });
      }
  });
  return fraction;
}

}  // namespace canomap
