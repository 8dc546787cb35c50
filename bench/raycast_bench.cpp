// Ray casting for annotation, issue #4: one 640x480 frame of a 50K-triangle object (armadillo,
// 52K faces) with clutter and a table, primary rays through every pixel centre.
// Writes the scene (PLY, metres, world frame) and the camera for the Blender and Open3D runs of
// bench/run_raycast_bench.py, then times: our packet caster on all threads and on one thread,
// single rtcIntersect1 rays (the naive way), and the whole annotation of the frame's masks.
#include <embree3/rtcore.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <limits>

#include "canomap/annotator/raycast.hpp"
#include "canomap/core/mesh_io.hpp"
#include "canomap/core/threads.hpp"

using namespace canomap;

namespace {
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
template <typename F>
double timeIt(F f, int repeats) {
  std::vector<double> t;
  for (int i = 0; i < repeats; ++i) {
    const auto a = std::chrono::steady_clock::now();
    f();
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count());
  }
  return median(t);
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: raycast_bench MESH OUT_DIR\n");
    return 2;
  }
  const std::filesystem::path out = argv[2];
  std::filesystem::create_directories(out);
  TriangleMesh object = loadMesh(argv[1]);
  // Centre, 25 cm tall, standing on the table.
  const Eigen::Vector3d lo = object.vertices.colwise().minCoeff(), hi = object.vertices.colwise().maxCoeff();
  object.vertices.rowwise() -= (0.5 * (lo + hi)).transpose();
  object.vertices *= 0.25 / (hi - lo).maxCoeff();
  object.vertices.col(2).array() -= object.vertices.col(2).minCoeff();

  // The scene in world coordinates: object, table, a few boxes as clutter.
  TriangleMesh scene = object;
  auto append = [&](const Vertices& v, const Faces& f) {
    const Eigen::Index n = scene.vertices.rows();
    scene.vertices.conservativeResize(n + v.rows(), 3);
    scene.vertices.bottomRows(v.rows()) = v;
    const Eigen::Index m = scene.faces.rows();
    scene.faces.conservativeResize(m + f.rows(), 3);
    scene.faces.bottomRows(f.rows()) = f.array() + int32_t(n);
  };
  Vertices table(4, 3);
  table << -0.6, -0.4, 0, 0.6, -0.4, 0, 0.6, 0.4, 0, -0.6, 0.4, 0;
  Faces table_f(2, 3);
  table_f << 0, 1, 2, 0, 2, 3;
  append(table, table_f);
  for (int k = 0; k < 4; ++k) {
    Vertices box(8, 3);
    for (int i = 0; i < 8; ++i) box.row(i) << (i & 1 ? 0.04 : -0.04) + 0.2 * std::cos(1.5 * k), (i & 2 ? 0.04 : -0.04) + 0.2 * std::sin(1.5 * k), (i & 4 ? 0.08 : 0.0);
    Faces bf(12, 3);
    bf << 0, 2, 3, 0, 3, 1, 4, 5, 7, 4, 7, 6, 0, 1, 5, 0, 5, 4, 2, 6, 7, 2, 7, 3, 0, 4, 6, 0, 6, 2, 1, 3, 7, 1, 7, 5;
    append(box, bf);
  }
  writePly(out / "scene.ply", scene, false);
  CameraIntrinsics cam;  // 640 x 480
  cam.fx = cam.fy = 615;
  cam.cx = 320.8, cam.cy = 238.2;
  const Pose T_world_cam = lookAt({0.45, -0.35, 0.35}, {0, 0, 0.11}, {0, 0, 1});
  {
    std::ofstream j(out / "camera.json");
    j << "{\"width\": 640, \"height\": 480, \"fx\": 615, \"fy\": 615, \"cx\": 320.8, \"cy\": 238.2, \"T_world_cam\": [";
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) j << T_world_cam.matrix()(r, c) << (r == 3 && c == 3 ? "" : ", ");
    j << "]}\n";
  }
  const double rays = 640.0 * 480.0;
  const int cores = defaultThreadCount();
  std::printf("scene: %lld triangles (object %lld), 640x480 = %.0f rays, %d cores\n", (long long)scene.faceCount(), (long long)object.faceCount(), rays, cores);

  int64_t hits_all = 0;
  for (int threads : {cores, 1}) {
    RayCaster caster(threads);
    caster.addMesh(scene.vertices, scene.faces, Pose::Identity());
    const double build = timeIt([&] { /* the build is timed below through a fresh caster */ }, 1);
    (void)build;
    caster.commit();
    PixelHits hits;
    const double t = timeIt([&] { hits = caster.cast(cam, T_world_cam, PixelRect::image(cam)); }, 15);
    int64_t n = 0;
    for (int32_t m : hits.mesh) n += m >= 0;
    if (threads == cores) hits_all = n;
    std::printf("packets_%dthreads_rays_per_s %.4g  (%.2f ms/frame, %lld hits)\n", threads, rays / t, 1e3 * t, (long long)n);
  }
  {
    const double t = timeIt([&] {
      RayCaster c(cores);
      c.addMesh(scene.vertices, scene.faces, Pose::Identity());
      c.commit();
    }, 5);
    std::printf("bvh_build_ms %.2f\n", 1e3 * t);
  }
  // The naive way: rtcIntersect1, one ray at a time, incoherent context, one thread.
  {
    RTCDevice device = rtcNewDevice("threads=1");
    RTCScene s = rtcNewScene(device);
    RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 12, size_t(scene.vertices.rows())));
    auto* f = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 12, size_t(scene.faces.rows())));
    for (Eigen::Index i = 0; i < scene.vertices.rows(); ++i)
      for (int c = 0; c < 3; ++c) v[3 * i + c] = float(scene.vertices(i, c));
    for (Eigen::Index i = 0; i < scene.faces.rows(); ++i)
      for (int c = 0; c < 3; ++c) f[3 * i + c] = uint32_t(scene.faces(i, c));
    rtcCommitGeometry(g);
    rtcAttachGeometry(s, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(s);
    int64_t n = 0;
    const double t = timeIt([&] {
      n = 0;
      RTCIntersectContext ctx;
      rtcInitIntersectContext(&ctx);
      const Eigen::Matrix3d R = T_world_cam.linear();
      const Eigen::Vector3d o = T_world_cam.translation();
      for (int y = 0; y < 480; ++y)
        for (int x = 0; x < 640; ++x) {
          const Eigen::Vector3d d = R * cam.rayDirection(x, y);
          RTCRayHit rh{};
          rh.ray.org_x = float(o.x()), rh.ray.org_y = float(o.y()), rh.ray.org_z = float(o.z());
          rh.ray.dir_x = float(d.x()), rh.ray.dir_y = float(d.y()), rh.ray.dir_z = float(d.z());
          rh.ray.tfar = std::numeric_limits<float>::infinity();
          rh.ray.mask = 0xFFFFFFFFu;
          rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
          rtcIntersect1(s, &ctx, &rh);
          n += rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
        }
    }, 5);
    std::printf("single_rtcIntersect1_1thread_rays_per_s %.4g  (%.2f ms/frame, %lld hits)\n", rays / t, 1e3 * t, (long long)n);
    rtcReleaseScene(s);
    rtcReleaseDevice(device);
  }
  std::printf("hits %lld\n", (long long)hits_all);
  return 0;
}
