#include "results.hpp"

#include <cstdio>

#include "canomap/core/files.hpp"

namespace canomap::inference {

void BopResults::add(int scene_id, int im_id, int obj_id, double score, const Pose& T, double seconds) {
  char buf[1024];
  const Eigen::Matrix3d R = T.linear();
  const Eigen::Vector3d t = T.translation() * 1000.0;
  std::snprintf(buf, sizeof buf, "%d,%d,%d,%.6f,%.9f %.9f %.9f %.9f %.9f %.9f %.9f %.9f %.9f,%.6f %.6f %.6f,%.6f\n", scene_id, im_id, obj_id, score,
                R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2), t.x(), t.y(), t.z(), seconds);
  lines_ += buf;
}

void BopResults::write(const std::filesystem::path& csv) const { writeFileAtomic(csv, "scene_id,im_id,obj_id,score,R,t,time\n" + lines_); }

}  // namespace canomap::inference
