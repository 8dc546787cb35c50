// Exact image-level ground truth by ray casting a frame's scene with Embree: for every pixel
// centre, the mesh and triangle seen there, where on the triangle, and at what depth.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "canomap/core/camera.hpp"
#include "canomap/core/mesh.hpp"

namespace canomap {

// A window of pixels; it may reach beyond the image (silhouettes that leave the frame).
struct PixelRect {
  int x = 0, y = 0, width = 0, height = 0;
  static PixelRect image(const CameraIntrinsics& k) { return {0, 0, k.width, k.height}; }
};

// The window covering the projection of `vertices` placed by T_cam_vertices, with a pixel of
// margin, reaching at most `limit` pixels beyond the image. `behind` is set (and the window is the
// whole limit) when a vertex lies behind the camera.
struct SilhouetteWindow {
  PixelRect rect;
  bool behind = false;
};
SilhouetteWindow silhouetteWindow(const CameraIntrinsics& camera, const Vertices& vertices, const Pose& T_cam_vertices, int limit);

struct PixelHits {
  PixelRect rect;
  std::vector<int32_t> mesh;      // index returned by RayCaster::addMesh, -1 where nothing is hit
  std::vector<int32_t> triangle;  // face index within that mesh
  std::vector<float> u, v;        // barycentrics: hit = (1-u-v) p0 + u p1 + v p2 of the face's corners
  std::vector<float> depth;       // z in the camera frame (metres), 0 where nothing is hit
  size_t index(int px, int py) const { return size_t(py - rect.y) * rect.width + (px - rect.x); }
};

class RayCaster {
 public:
  explicit RayCaster(int threads = 0);  // 0: all cores
  ~RayCaster();
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;

  // Adds a triangle mesh placed in the world by `T_world_mesh`. Returns its index (0, 1, ...).
  // `group_mask` selects which casts see it (see cast()); by default every cast does.
  int addMesh(const Vertices& vertices, const Faces& faces, const Pose& T_world_mesh, uint32_t group_mask = 0xFFFFFFFFu);
  void commit();  // builds the BVH; call once after the last addMesh
  int meshCount() const;

  // One ray per pixel centre of `rect` (coherent 4x4 packets over all threads). Only meshes
  // whose group_mask shares a bit with `ray_mask` are seen (e.g. one object alone).
  PixelHits cast(const CameraIntrinsics& camera, const Pose& T_world_cam, PixelRect rect, uint32_t ray_mask = 0xFFFFFFFFu) const;

  // One ray through each sub-pixel position (u, v) (pixel centres at integers). Returns, per
  // point, the mesh hit (-1 for none) and the z-depth of the hit.
  std::vector<std::pair<int32_t, float>> castPoints(const CameraIntrinsics& camera, const Pose& T_world_cam,
                                                    const std::vector<Eigen::Vector2d>& points, uint32_t ray_mask = 0xFFFFFFFFu) const;

  // Fraction of S x S stratified rays in each pixel of `rect` whose first hit is mesh `mesh`
  // (anti-aliased coverage, comparable to a renderer's pixel filter).
  std::vector<float> coverage(const CameraIntrinsics& camera, const Pose& T_world_cam, PixelRect rect, int mesh, int samples_per_axis,
                              uint32_t ray_mask = 0xFFFFFFFFu) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace canomap
