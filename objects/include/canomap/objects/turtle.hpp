// The default object: a plush-turtle-like scan made by the project (the paper's test subject was a
// plush turtle). A domed shell with a rim, a belly, a head on a neck with eyes, four flippers and a
// tail, as overlapping ellipsoids joined into one watertight surface by CGAL's alpha wrapping;
// textured like a plush's printed fabric (shell scutes, rim segments, belly plates, spotted skin,
// eyes) baked from a solid texture into a per-triangle atlas. It is written the way a phone
// scanning app hands a scan over: OBJ + MTL + JPEG, and GLB.
//
// Frame of the files: metres, x forward (head), y to the turtle's left, z up; it rests on z = 0.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

#include "canomap/core/mesh_io.hpp"

namespace canomap {

struct TurtleOptions {
  double alpha_m = 0.0019;   // alpha wrapping's alpha: sets the triangle size (about 25K vertices)
  double offset_m = 0.0012;  // how far the surface lies outside the ellipsoids (rounds the joints)
  int texture_size = 2048;   // square texture, pixels (grows when the triangles do not fit)
  uint64_t seed = 7;         // the skin's spots and the scutes' colours
};

TexturedScan makeTurtle(const TurtleOptions& options = {});

struct TurtleFiles {
  std::filesystem::path obj, glb, parts;
  int64_t vertices = 0, faces = 0;
};

// Writes DIR/turtle.obj (+ .mtl, .jpg), DIR/turtle.glb and DIR/parts.json: the parts back, belly,
// head, left_hand, right_hand, left_foot, right_foot as seed points in the files' frame (parts.json
// "frame": "scan"; see canomap/parts/parts.hpp), for the grasp strategies.
TurtleFiles writeTurtle(const std::filesystem::path& dir, const TurtleOptions& options = {});

}  // namespace canomap
