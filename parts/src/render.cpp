// `canomap parts render`: the canonical mesh ray cast (Embree, through the annotator's RayCaster)
// from three views, each pixel coloured by the part of the nearest corner of the triangle it sees.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "canomap/annotator/raycast.hpp"
#include "canomap/core/camera.hpp"
#include "canomap/core/image.hpp"
#include "canomap/parts/ui.hpp"

namespace canomap {

namespace {

cv::Scalar bgr(const Eigen::Vector3f& c) { return cv::Scalar(255 * c.z(), 255 * c.y(), 255 * c.x()); }

Eigen::Vector3d vertexNormal(const TriangleMesh& mesh, int32_t v) {
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  for (Eigen::Index f = 0; f < mesh.faces.rows(); ++f)
    for (int c = 0; c < 3; ++c)
      if (mesh.faces(f, c) == v) {
        const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0)), b = mesh.vertices.row(mesh.faces(f, 1)), d = mesh.vertices.row(mesh.faces(f, 2));
        n += (b - a).cross(d - a);  // area-weighted
      }
  return n.norm() > 0 ? n.normalized() : Eigen::Vector3d::UnitZ();
}

}  // namespace

void renderParts(const ObjectBundle& bundle, const PartSet& parts, const std::filesystem::path& png, const PartsRenderOptions& options) {
  const TriangleMesh mesh = bundle.canonicalMesh();
  const int64_t n = mesh.vertexCount();
  // Which part each vertex is drawn in: the last part listing it (later parts are drawn on top).
  std::vector<int32_t> part_of(size_t(n), -1);
  for (size_t p = 0; p < parts.parts.size(); ++p)
    for (int32_t v : parts.parts[p].vertices)
      if (v >= 0 && v < n) part_of[size_t(v)] = int32_t(p);

  const Eigen::Vector3d lo = mesh.vertices.colwise().minCoeff(), hi = mesh.vertices.colwise().maxCoeff();
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const double radius = 0.5 * (hi - lo).norm();
  const int S = options.view_size;
  CameraIntrinsics cam;
  cam.width = cam.height = S;
  const double fov = 35.0 * M_PI / 180.0;
  cam.fx = cam.fy = 0.5 * S / std::tan(0.5 * fov);
  cam.cx = cam.cy = 0.5 * (S - 1);
  const double distance = 0.92 * radius / std::sin(0.5 * fov);

  RayCaster caster;
  caster.addMesh(mesh.vertices, mesh.faces, Pose::Identity());
  caster.commit();

  // Both sides of the mirror plane (left and right parts), then a view across it; without a
  // symmetry map, the plane is taken as z = 0 of the canonical frame. Each view is raised a little.
  const int a = bundle.hasSymmetry() ? bundle.mirrorAxis() : 2;
  const int b = a == 1 ? 2 : 1;
  const int c = 3 - a - b;
  auto axis = [](int i) { return Eigen::Vector3d(Eigen::Vector3d::Unit(i)); };
  struct View {
    std::string label;
    Eigen::Vector3d direction;  // from the object's centre to the camera
    Eigen::Vector3d up;
  };
  const char* names = "xyz";
  const View views[3] = {{std::string("from +") + names[a], axis(a) + 0.3 * axis(b) + 0.25 * axis(c), axis(b)},
                         {std::string("from -") + names[a], -axis(a) + 0.3 * axis(b) - 0.25 * axis(c), axis(b)},
                         {std::string("from +") + names[b], axis(b) + 0.3 * axis(a) + 0.25 * axis(c), axis(c)}};

  const int legend_rows = int(std::max<size_t>(1, parts.parts.size()));
  const int legend_h = 16 + 22 * legend_rows;
  cv::Mat canvas(S + legend_h, 3 * S, CV_8UC3, cv::Scalar(255, 255, 255));
  const Eigen::Vector3f grey(0.78f, 0.78f, 0.76f);

  for (int vi = 0; vi < 3; ++vi) {
    const Eigen::Vector3d eye = centre + distance * views[vi].direction.normalized();
    const Pose T_world_cam = lookAt(eye, centre, views[vi].up);
    const PixelHits hits = caster.cast(cam, T_world_cam, PixelRect::image(cam));
    cv::Mat view = canvas(cv::Rect(vi * S, 0, S, S));
    std::vector<Eigen::Vector2d> label_sum(parts.parts.size(), Eigen::Vector2d::Zero());
    std::vector<int> label_count(parts.parts.size(), 0);
    for (int y = 0; y < S; ++y)
      for (int x = 0; x < S; ++x) {
        const size_t i = hits.index(x, y);
        if (hits.mesh[i] < 0) continue;
        const int32_t f = hits.triangle[i];
        const float u = hits.u[i], v = hits.v[i], w = 1 - u - v;
        const int corner = w >= u && w >= v ? 0 : u >= v ? 1 : 2;
        const int32_t vertex = mesh.faces(f, corner);
        const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0)), b = mesh.vertices.row(mesh.faces(f, 1)), c = mesh.vertices.row(mesh.faces(f, 2));
        const Eigen::Vector3d normal = (b - a).cross(c - a).normalized();
        const Eigen::Vector3d p = (1 - u - v) * a + u * b + v * c;
        const double shade = 0.35 + 0.65 * std::abs(normal.dot((eye - p).normalized()));
        const int32_t part = part_of[size_t(vertex)];
        const Eigen::Vector3f base = part >= 0 ? partColor(parts.parts[size_t(part)], size_t(part)) : grey;
        const Eigen::Vector3f c3 = base * float(shade);
        view.at<cv::Vec3b>(y, x) = cv::Vec3b(uint8_t(255 * c3.z()), uint8_t(255 * c3.y()), uint8_t(255 * c3.x()));
        if (part >= 0) label_sum[size_t(part)] += Eigen::Vector2d(x, y), ++label_count[size_t(part)];
      }
    const Pose T_cam_world = T_world_cam.inverse();
    for (size_t p = 0; p < parts.parts.size(); ++p) {
      const PartDefinition& part = parts.parts[p];
      if (isGraspPoint(part, bundle.diameterM())) {
        // A marker at the seed and its normal, drawn whether or not the seed faces this view.
        const int32_t s = part.seed_vertices[0];
        const Eigen::Vector3d at = mesh.vertices.row(s);
        const Eigen::Vector3d tip = at + 0.12 * bundle.diameterM() * vertexNormal(mesh, s);
        const Eigen::Vector2d a2 = cam.project(T_cam_world * at), t2 = cam.project(T_cam_world * tip);
        cv::arrowedLine(view, cv::Point2d(a2.x(), a2.y()), cv::Point2d(t2.x(), t2.y()), bgr(partColor(part, p)), 2, cv::LINE_AA, 0, 0.2);
        cv::circle(view, cv::Point2d(a2.x(), a2.y()), 6, bgr(partColor(part, p)), -1, cv::LINE_AA);
        cv::circle(view, cv::Point2d(a2.x(), a2.y()), 6, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
      }
      if (label_count[p] < 12) continue;  // not (or hardly) visible from here
      const Eigen::Vector2d m = label_sum[p] / label_count[p];
      const cv::Point org(int(m.x()) - 4 * int(part.name.size()), int(m.y()) + 4);
      cv::putText(view, part.name, org, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(255, 255, 255), 3, cv::LINE_AA);
      cv::putText(view, part.name, org, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    }
    cv::putText(view, views[vi].label, cv::Point(10, 22), cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
    cv::rectangle(canvas, cv::Rect(vi * S, 0, S, S), cv::Scalar(220, 220, 220), 1);
  }

  // Legend: colour, name, vertex count, radius.
  int y = S + 24;
  if (parts.parts.empty())
    cv::putText(canvas, bundle.name() + ": no parts", cv::Point(12, y), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  for (size_t p = 0; p < parts.parts.size(); ++p, y += 22) {
    const PartDefinition& part = parts.parts[p];
    cv::rectangle(canvas, cv::Rect(12, y - 13, 16, 16), bgr(partColor(part, p)), -1);
    char line[256];
    std::snprintf(line, sizeof line, "%s: %zu vertices, %zu seed(s), radius %.4f m (%.1f%% of the diameter)%s", part.name.c_str(), part.vertices.size(),
                  part.seed_vertices.size(), part.geodesic_radius_m, 100.0 * part.geodesic_radius_m / bundle.diameterM(),
                  isGraspPoint(part, bundle.diameterM()) ? ", grasp point" : "");
    cv::putText(canvas, line, cv::Point(36, y), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }

  RgbImage out(canvas.cols, canvas.rows);
  for (int yy = 0; yy < canvas.rows; ++yy)
    for (int x = 0; x < canvas.cols; ++x) {
      const cv::Vec3b c = canvas.at<cv::Vec3b>(yy, x);
      uint8_t* o = out.at(x, yy);
      o[0] = c[2], o[1] = c[1], o[2] = c[0];
    }
  writePng(png, out);
}

}  // namespace canomap
