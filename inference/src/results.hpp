// The BOP19 results file (scene_id,im_id,obj_id,score,R,t,time: R row-major, t in mm, time in
// seconds per image), as the BOP toolkit's inout.load_bop_results reads it.
#pragma once

#include <filesystem>
#include <string>

#include "canomap/core/camera.hpp"

namespace canomap::inference {

class BopResults {
 public:
  void add(int scene_id, int im_id, int obj_id, double score, const Pose& T_cam_obj, double seconds);
  void write(const std::filesystem::path& csv) const;  // atomic

 private:
  std::string lines_;
};

}  // namespace canomap::inference
