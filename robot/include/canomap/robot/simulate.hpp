// The physics check of a grasp plan (MuJoCo 2.2.2, Debian's libmujoco-dev): the table, the object
// as a free body, floating parallel-jaw grippers that follow the plan's waypoints.
#pragma once

#include <filesystem>
#include <string>

#include "canomap/robot/grasp.hpp"

namespace canomap {

struct SimObject {
  Vertices vertices;  // object frame (the deformed shape where the frame is deformed), metres
  Faces faces;        // closed: the volume, centre of mass and inertia come from it
  Pose T_world_obj = Pose::Identity();  // where it lies (ground truth in eval)
  double density_kg_m3 = 300;  // a stuffed plush; mass = density x the mesh's volume
};

struct SimOptions {
  int convex_pieces = 96;   // MuJoCo collides a mesh by its convex hull: the mesh is split into
                            // this many pieces (k-means over its vertices), one hull each
  double timestep_s = 0.001;
  double settle_s = 1.0;    // the object comes to rest on the table first (see the two checks below)
  // Not at rest: the object moved more than this during settling (the pose it was given is not a
  // resting pose without the rest of its scene, e.g. it leant on clutter): the grasp is not run.
  double rest_tolerance_m = 0.02;
  double rest_speed_m_s = 0.01;  // ... or still moves faster than this at the end of settling
  double hold_s = 2.0;      // held after the lift (and after the hand-off)
  double min_rise_fraction = 0.7;  // lifted: the object rose by this fraction of the lift
  std::filesystem::path xml_out;   // when set, the scene is written there (for MuJoCo's viewer)
  bool trace = false;              // print the object's and the arms' positions and contacts every 0.1 s (stderr)
};

struct SimResult {
  bool at_rest = true;       // the object stayed where it was put while settling
  bool lifted = false;       // M3: lifted and still held at the end of the hold
  bool handed_off = false;   // M4: arm 2 holds it after arm 1 let go (only with a hand-off plan)
  double rise_m = 0;         // of the object's centre of mass, at the end of the hold
  double mass_kg = 0;
  int pieces = 0;            // convex pieces the object was given
  double simulated_s = 0;
  std::string note;
};

// Throws Error when MuJoCo refuses the scene (the message is MuJoCo's).
SimResult simulateGrasp(const GraspPlan& plan, const SimObject& object, const GripperProfile& gripper, const SimOptions& options = {});

}  // namespace canomap
