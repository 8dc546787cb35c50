// The grasp check in MuJoCo. Scene: a table plane at z = 0; the object as a free body (mass and
// inertia from its closed mesh and a density), collided through convex pieces (MuJoCo collides a
// mesh by its hull, so one hull would fill a turtle's gaps between flippers); one or two floating
// parallel-jaw grippers: a mocap body (the arm, position-controlled) carrying two fingers on
// slide joints, each closed by a force-limited position actuator. The mocap bodies follow the
// plan's waypoints in time.
#include "canomap/robot/simulate.hpp"

#include <mujoco/mujoco.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <sstream>

#include "canomap/core/error.hpp"
#include "canomap/core/files.hpp"
#include "canomap/core/progress.hpp"

namespace canomap {

namespace {

struct MassProperties {
  double mass = 0;
  Eigen::Vector3d com = Eigen::Vector3d::Zero();
  Eigen::Matrix3d inertia = Eigen::Matrix3d::Identity();  // about the centre of mass
};

// Signed tetrahedra from the origin to every face (the divergence theorem): exact for a closed
// mesh, orientation-agnostic (the sign is fixed at the end).
MassProperties massProperties(const Vertices& v, const Faces& f, double density) {
  double vol = 0;
  Eigen::Vector3d first = Eigen::Vector3d::Zero();
  Eigen::Matrix3d second = Eigen::Matrix3d::Zero();  // integral of x x^T over the volume
  for (Eigen::Index i = 0; i < f.rows(); ++i) {
    const Eigen::Vector3d a = v.row(f(i, 0)), b = v.row(f(i, 1)), c = v.row(f(i, 2));
    const double V = a.dot(b.cross(c)) / 6.0;
    vol += V;
    first += V * (a + b + c) / 4.0;
    const Eigen::Vector3d s = a + b + c;
    second += V / 20.0 * (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose());
  }
  if (vol < 0) vol = -vol, first = -first, second = -second;
  MassProperties m;
  if (vol < 1e-9) return m;
  m.mass = density * vol;
  m.com = first / vol;
  const Eigen::Matrix3d C = density * second - m.mass * m.com * m.com.transpose();  // about the centre of mass
  m.inertia = C.trace() * Eigen::Matrix3d::Identity() - C;
  return m;
}

// k-means over the vertices (farthest-point start, deterministic): the pieces whose hulls stand in
// for the mesh. Each piece also gets its points moved a little inwards along the vertex normals,
// so that a patch of a flat side has a hull with volume.
std::vector<std::vector<Eigen::Vector3d>> convexPieces(const Vertices& v, const Faces& f, int k) {
  const Eigen::Index n = v.rows();
  Vertices normals = Vertices::Zero(n, 3);
  for (Eigen::Index i = 0; i < f.rows(); ++i) {
    const Eigen::Vector3d a = v.row(f(i, 0)), b = v.row(f(i, 1)), c = v.row(f(i, 2));
    const Eigen::Vector3d fn = (b - a).cross(c - a);
    for (int j = 0; j < 3; ++j) normals.row(f(i, j)) += fn.transpose();
  }
  const Eigen::Vector3d centre = v.colwise().mean().transpose();
  double signed_out = 0;  // outward or inward winding?
  for (Eigen::Index i = 0; i < n; ++i) signed_out += normals.row(i).dot(v.row(i) - centre.transpose());
  const double outward = signed_out >= 0 ? 1.0 : -1.0;
  k = int(std::clamp<Eigen::Index>(k, 1, std::max<Eigen::Index>(1, n / 24)));  // pieces of at least ~24 vertices
  std::vector<Eigen::Vector3d> centres;
  for (Eigen::Index i : farthestPoints(v, k)) centres.push_back(v.row(i).transpose());
  std::vector<int> label(size_t(n), 0);
  for (int it = 0; it < 12; ++it) {
    for (Eigen::Index i = 0; i < n; ++i) {
      double best = INFINITY;
      for (int c = 0; c < k; ++c)
        if (const double d = (v.row(i).transpose() - centres[size_t(c)]).squaredNorm(); d < best) best = d, label[size_t(i)] = c;
    }
    std::vector<Eigen::Vector3d> sum(size_t(k), Eigen::Vector3d::Zero());
    std::vector<int> count(size_t(k), 0);
    for (Eigen::Index i = 0; i < n; ++i) sum[size_t(label[size_t(i)])] += v.row(i).transpose(), ++count[size_t(label[size_t(i)])];
    for (int c = 0; c < k; ++c)
      if (count[size_t(c)]) centres[size_t(c)] = sum[size_t(c)] / count[size_t(c)];
  }
  // A piece holds its vertices and every vertex of a face it shares with another piece, so that
  // neighbouring hulls overlap across that face: a coarse mesh's faces are wider than a pad, and
  // hulls of the vertices alone would leave a gap between pieces that a jaw closes through.
  std::vector<std::vector<Eigen::Index>> members(static_cast<size_t>(k));
  for (Eigen::Index i = 0; i < n; ++i) members[size_t(label[size_t(i)])].push_back(i);
  for (Eigen::Index i = 0; i < f.rows(); ++i)
    for (int j = 0; j < 3; ++j) {
      const int c = label[size_t(f(i, j))];
      for (int l = 0; l < 3; ++l)
        if (label[size_t(f(i, l))] != c) members[size_t(c)].push_back(f(i, l));
    }
  std::vector<std::vector<Eigen::Vector3d>> pieces(static_cast<size_t>(k));
  for (size_t c = 0; c < members.size(); ++c) {
    std::sort(members[c].begin(), members[c].end());
    members[c].erase(std::unique(members[c].begin(), members[c].end()), members[c].end());
    double radius = 0;
    for (const Eigen::Index i : members[c]) radius = std::max(radius, (v.row(i).transpose() - centres[c]).norm());
    const double inward = std::clamp(0.25 * radius, 0.002, 0.01);
    for (const Eigen::Index i : members[c]) {
      const Eigen::Vector3d p = v.row(i).transpose();
      pieces[c].push_back(p);
      const double nn = normals.row(i).norm();
      if (nn > 0) pieces[c].push_back(p - outward * inward * normals.row(i).transpose() / nn);
    }
  }
  // qhull refuses flat or degenerate point sets: such a piece (a patch along an edge, a corner's
  // few points) is merged into the nearest piece with some thickness in every direction.
  auto solid = [](const std::vector<Eigen::Vector3d>& p) {
    if (p.size() < 8) return false;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& q : p) mean += q;
    mean /= double(p.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const auto& q : p) cov += (q - mean) * (q - mean).transpose();
    cov /= double(p.size());
    return Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov, Eigen::EigenvaluesOnly).eigenvalues()[0] > 0.0005 * 0.0005;
  };
  std::vector<std::vector<Eigen::Vector3d>> kept;
  std::vector<Eigen::Vector3d> kept_centre, orphans;
  for (size_t c = 0; c < pieces.size(); ++c) {
    if (solid(pieces[c])) kept.push_back(std::move(pieces[c])), kept_centre.push_back(centres[c]);
    else orphans.insert(orphans.end(), pieces[c].begin(), pieces[c].end());
  }
  if (kept.empty()) {  // nothing solid on its own: one hull of everything
    kept.push_back(orphans);
    return kept;
  }
  for (const auto& q : orphans) {
    size_t best = 0;
    for (size_t c = 1; c < kept.size(); ++c)
      if ((q - kept_centre[c]).squaredNorm() < (q - kept_centre[best]).squaredNorm()) best = c;
    kept[best].push_back(q);
  }
  return kept;
}

std::string vec(const Eigen::Vector3d& p) {
  std::ostringstream s;
  s.precision(9);
  s << p.x() << " " << p.y() << " " << p.z();
  return s.str();
}

std::string quat(const Eigen::Matrix3d& R) {
  const Eigen::Quaterniond q(R);
  std::ostringstream s;
  s.precision(12);
  s << q.w() << " " << q.x() << " " << q.y() << " " << q.z();
  return s.str();
}

// A gripper: mocap body `name` at `T` with fingers `name`_l / `name`_r (slide joints along -y / +y
// of the tool frame, 0 = open) and their actuators.
std::string gripperXml(const std::string& name, const Pose& T, const GripperProfile& g) {
  const double a = 0.5 * g.max_aperture_m, t = 0.5 * g.finger_thickness_m, L = 0.5 * g.finger_length_m, w = 0.5 * g.finger_width_m;
  const double mu = g.friction;
  std::ostringstream s;
  // The arm: a mocap body (kinematic, position-controlled) that a weld ties the gripper to. The
  // gripper itself is a free body, so that its pads have velocities and friction acts (a mocap
  // body moves by jumps that contacts do not see as motion).
  s << "<body name='" << name << "_arm' mocap='true' pos='" << vec(T.translation()) << "' quat='" << quat(T.linear()) << "'/>\n";
  s << "<body name='" << name << "' pos='" << vec(T.translation()) << "' quat='" << quat(T.linear()) << "'>\n"
    << "  <freejoint/>\n"
    << "  <inertial pos='0 0 " << L + 0.012 << "' mass='" << g.mass_kg << "' diaginertia='0.002 0.002 0.002'/>\n"
    << "  <geom name='" << name << "_palm' type='box' size='" << w + 0.005 << " " << a + 2 * t << " 0.01' pos='0 0 " << L + 0.012
    << "' rgba='.3 .3 .3 1' friction='" << mu << " 0.02 0.001'/>\n";
  // MuJoCo's default contact softness scales with the bodies' masses: a 100 N squeeze by a light
  // finger would sink centimetres into the object. The pads' and the object's contacts get a
  // stiffness of their own (negative solref: N/m and N s/m), about 3 mm of give at 100 N.
  // Each pad is a grid of tiles: MuJoCo 2.2 makes one contact per pair of convex geoms, and a pad
  // touching the object at a single point would hold no torque across its face (a part held off
  // its centre of mass would turn out of the jaws); tiles touch at several points, as a pad's area
  // does.
  constexpr int kTilesAcross = 2, kTilesAlong = 3;
  for (const char* side : {"l", "r"}) {
    const double sign = side[0] == 'l' ? 1 : -1;
    s << "  <body name='" << name << "_" << side << "' pos='0 " << sign * (a + t) << " 0'>\n"
      << "    <joint name='" << name << "_" << side << "' type='slide' axis='0 " << -sign << " 0' range='0 " << a << "' damping='40'/>\n";
    for (int i = 0; i < kTilesAcross; ++i)
      for (int k = 0; k < kTilesAlong; ++k)
        s << "    <geom type='box' size='" << w / kTilesAcross << " " << t << " " << L / kTilesAlong << "' pos='" << -w + (2 * i + 1) * w / kTilesAcross << " 0 "
          << -L + (2 * k + 1) * L / kTilesAlong << "' mass='" << 0.3 / (kTilesAcross * kTilesAlong)
          << "' condim='6' priority='1' solimp='0.95 0.99 0.001' friction='" << mu << " 0.05 0.002' solref='0.004 1' rgba='.8 .5 .1 1'/>\n";
    s << "  </body>\n";
  }
  s << "</body>\n";
  return s.str();
}

std::string actuatorXml(const std::string& name, const GripperProfile& g) {
  std::ostringstream s;
  for (const char* side : {"l", "r"})
    s << "<position name='" << name << "_" << side << "' joint='" << name << "_" << side << "' kp='" << g.closing_force_n / 0.004
      << "' forcelimited='true' forcerange='" << -g.closing_force_n << " " << g.closing_force_n << "'/>\n";
  return s.str();
}

struct Model {
  mjModel* m = nullptr;
  mjData* d = nullptr;
  ~Model() {
    if (d) mj_deleteData(d);
    if (m) mj_deleteModel(m);
  }
};

}  // namespace

SimResult simulateGrasp(const GraspPlan& plan, const SimObject& object, const GripperProfile& g, const SimOptions& o) {
  SimResult r;
  const MassProperties mp = massProperties(object.vertices, object.faces, object.density_kg_m3);
  if (mp.mass <= 0) throw Error("simulate: the object's mesh encloses no volume (is it closed?)");
  r.mass_kg = mp.mass;
  const auto pieces = convexPieces(object.vertices, object.faces, o.convex_pieces);
  r.pieces = int(pieces.size());

  std::ostringstream x;
  x << "<mujoco model='canomap grasp'>\n"
    << "<compiler autolimits='true'/>\n"
    // Room for the contacts of two grippers' tiled pads on many pieces (MuJoCo 2.2 drops the
    // contacts that do not fit, with a warning, and a grasp then slips for no physical reason).
    << "<size njmax='6000' nconmax='1500'/>\n"
    << "<option timestep='" << o.timestep_s << "' gravity='0 0 -9.81' cone='elliptic' impratio='10' noslip_iterations='3'/>\n"
    << "<asset>\n";
  for (size_t i = 0; i < pieces.size(); ++i) {
    x << "<mesh name='piece" << i << "' vertex='";
    x.precision(9);
    for (const auto& p : pieces[i]) x << p.x() << " " << p.y() << " " << p.z() << " ";
    x << "'/>\n";
  }
  x << "</asset>\n<worldbody>\n"
    << "<geom name='table' type='plane' size='2 2 0.1' friction='0.8 0.02 0.001'/>\n"
    << "<body name='object' pos='" << vec(object.T_world_obj.translation()) << "' quat='" << quat(object.T_world_obj.linear()) << "'>\n"
    << "  <freejoint/>\n";
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(mp.inertia);
  Eigen::Matrix3d axes = eig.eigenvectors();
  if (axes.determinant() < 0) axes.col(2) = -axes.col(2);
  const Eigen::Vector3d I = eig.eigenvalues().cwiseMax(1e-9);
  x << "  <inertial pos='" << vec(mp.com) << "' quat='" << quat(axes) << "' mass='" << mp.mass << "' diaginertia='" << vec(I) << "'/>\n";
  for (size_t i = 0; i < pieces.size(); ++i) x << "  <geom type='mesh' mesh='piece" << i << "' friction='0.6 0.02 0.001' rgba='.2 .6 .3 1'/>\n";
  x << "</body>\n";
  const bool two = plan.has_handoff;
  // Arm 2 waits out of the way while arm 1 carries the object (the object swings under arm 1 on
  // the way, and it met arm 2's jaws when they waited at their approach pose): 20 cm further out
  // along its approach, until arm 1 is at the hand-off.
  Pose standby2 = Pose::Identity();
  if (two) {
    standby2 = plan.arm2.poses.front().second;
    const Eigen::Vector3d out = plan.arm2.poses.front().second.translation() - plan.arm2.poses[2].second.translation();
    if (out.norm() > 1e-9) standby2.translation() += 0.2 * out.normalized();
  }
  x << gripperXml("g1", plan.arm1.poses.front().second, g);
  if (two) x << gripperXml("g2", standby2, g);
  x << "</worldbody>\n<actuator>\n" << actuatorXml("g1", g);
  if (two) x << actuatorXml("g2", g);
  // The jaws move together, as a parallel gripper's linkage makes them (the object is centred,
  // not pushed by whichever finger arrives first).
  x << "</actuator>\n<equality>\n<joint joint1='g1_l' joint2='g1_r' solref='0.004 1'/>\n<weld body1='g1_arm' body2='g1' solref='0.004 1'/>\n";
  if (two) x << "<joint joint1='g2_l' joint2='g2_r' solref='0.004 1'/>\n<weld body1='g2_arm' body2='g2' solref='0.004 1'/>\n";
  x << "</equality>\n</mujoco>\n";
  const std::string xml = x.str();
  if (!o.xml_out.empty()) writeFileAtomic(o.xml_out, xml);

  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  if (mj_makeEmptyFileVFS(vfs.get(), "scene.xml", int(xml.size())) != 0) throw Error("simulate: MuJoCo's VFS refused the scene");
  std::memcpy(vfs->filedata[vfs->nfile - 1], xml.data(), xml.size());
  char err[1000] = "";
  Model sim;
  sim.m = mj_loadXML("scene.xml", vfs.get(), err, sizeof err);
  mj_deleteVFS(vfs.get());
  if (!sim.m) throw Error(std::string("simulate: MuJoCo: ") + err);
  sim.d = mj_makeData(sim.m);
  mjModel* m = sim.m;
  mjData* d = sim.d;
  mj_forward(m, d);  // positions (xipos) of the initial state
  const int obj = mj_name2id(m, mjOBJ_BODY, "object");
  auto com = [&] { return Eigen::Vector3d(d->xipos[3 * obj], d->xipos[3 * obj + 1], d->xipos[3 * obj + 2]); };
  const int g1 = m->body_mocapid[mj_name2id(m, mjOBJ_BODY, "g1_arm")];
  const int g2 = two ? m->body_mocapid[mj_name2id(m, mjOBJ_BODY, "g2_arm")] : -1;
  const int j1 = mj_name2id(m, mjOBJ_JOINT, "g1_l");
  const int j2 = two ? mj_name2id(m, mjOBJ_JOINT, "g2_l") : j1;
  const int grip_body[2] = {mj_name2id(m, mjOBJ_BODY, "g1"), two ? mj_name2id(m, mjOBJ_BODY, "g2") : -1};
  const double closed = 0.5 * g.max_aperture_m;  // actuator target: the pads meet (force-limited)

  auto setMocap = [&](int id, const Pose& T) {
    for (int k = 0; k < 3; ++k) d->mocap_pos[3 * id + k] = T.translation()[k];
    const Eigen::Quaterniond q(T.linear());
    d->mocap_quat[4 * id] = q.w(), d->mocap_quat[4 * id + 1] = q.x(), d->mocap_quat[4 * id + 2] = q.y(), d->mocap_quat[4 * id + 3] = q.z();
  };
  Pose at1 = plan.arm1.poses.front().second, at2 = standby2;
  // Moves arm `which` to T over `seconds` along a straight line with a minimum-jerk profile (an
  // arm accelerates and brakes; a jump to full speed would shake the object out of the jaws). The
  // arms keep their orientation.
  // Contacts of the object with the table, gripper 1 and gripper 2.
  auto touching = [&] {
    std::array<int, 3> n{0, 0, 0};
    for (int c = 0; c < d->ncon; ++c) {
      const int b1 = m->body_rootid[m->geom_bodyid[d->contact[c].geom1]], b2 = m->body_rootid[m->geom_bodyid[d->contact[c].geom2]];
      const int other = b1 == obj ? b2 : b2 == obj ? b1 : -2;
      if (other == 0) ++n[0];
      else if (other == grip_body[0]) ++n[1];
      else if (other == grip_body[1]) ++n[2];
    }
    return n;
  };
  auto run = [&](double seconds, int which, const Pose* T) {
    const Pose from = which == 1 ? at1 : at2;
    const int steps = std::max(1, int(std::lround(seconds / m->opt.timestep)));
    for (int s = 1; s <= steps; ++s) {
      if (T) {
        Pose now = *T;
        const double u = double(s) / steps, progress = u * u * u * (10 - 15 * u + 6 * u * u);
        now.translation() = from.translation() + (T->translation() - from.translation()) * progress;
        setMocap(which == 1 ? g1 : g2, now);
      }
      mj_step(m, d);
      if ((s & 255) == 0) throwIfInterrupted();
      if (o.trace && s % 100 == 0) {
        std::fprintf(stderr, "t %.2f com %.3f %.3f %.3f g1 %.3f %.3f %.3f fingers %.4f %.4f", d->time, com().x(), com().y(), com().z(), d->mocap_pos[3 * g1],
                     d->mocap_pos[3 * g1 + 1], d->mocap_pos[3 * g1 + 2], d->qpos[m->jnt_qposadr[j1]], d->qpos[m->jnt_qposadr[j1 + 1]]);
        if (two)
          std::fprintf(stderr, " g2 %.3f %.3f %.3f fingers %.4f %.4f", d->mocap_pos[3 * g2], d->mocap_pos[3 * g2 + 1], d->mocap_pos[3 * g2 + 2],
                       d->qpos[m->jnt_qposadr[j2]], d->qpos[m->jnt_qposadr[j2 + 1]]);
        const std::array<int, 3> t = touching();
        std::fprintf(stderr, " contacts: table %d g1 %d g2 %d\n", t[0], t[1], t[2]);
      }
    }
    if (T) (which == 1 ? at1 : at2) = *T;
    r.simulated_s = d->time;
  };
  auto grip = [&](int which, bool close) {
    const int base = which == 1 ? 0 : 2;
    d->ctrl[base] = d->ctrl[base + 1] = close ? closed : 0.0;
  };
  auto pose1 = [&](const std::string& name) -> const Pose& {
    for (const auto& [n, T] : plan.arm1.poses)
      if (n == name) return T;
    throw Error("simulate: the plan has no arm1 pose '" + name + "'");
  };

  grip(1, false);
  if (two) grip(2, false);
  const Eigen::Vector3d start = com();
  // At rest: it moved little while settling and is not still moving (an object balanced on an edge
  // tips over slowly at first).
  constexpr double kLastStretch = 0.1;
  run(std::max(0.0, o.settle_s - kLastStretch), 1, nullptr);
  const Eigen::Vector3d before = com();
  run(kLastStretch, 1, nullptr);
  const double z0 = com().z(), speed = (com() - before).norm() / kLastStretch;
  if ((com() - start).norm() > o.rest_tolerance_m || speed > o.rest_speed_m_s) {
    r.at_rest = false;
    r.note = "not at rest: the object moved " + std::to_string((com() - start).norm()) + " m while settling and moves at " + std::to_string(speed) +
             " m/s (it needs the rest of its scene)";
    return r;
  }
  run(0.6, 1, &pose1("pregrasp"));
  run(0.6, 1, &pose1("grasp"));
  grip(1, true);
  run(0.6, 1, nullptr);
  run(1.0, 1, &pose1("lift"));
  run(o.hold_s, 1, nullptr);
  r.rise_m = com().z() - z0;
  const double lift = pose1("lift").translation().z() - pose1("grasp").translation().z();
  r.lifted = r.rise_m >= o.min_rise_fraction * lift;
  if (!r.lifted) {
    r.note = "not lifted: the object rose " + std::to_string(r.rise_m) + " m of " + std::to_string(lift) + " m";
    return r;
  }
  if (!two) return r;

  run(1.5, 1, &pose1("handoff"));
  run(0.5, 1, nullptr);
  const Pose& a2 = plan.arm2.poses[0].second;  // approach
  const Pose& p2 = plan.arm2.poses[1].second;  // pregrasp
  const Pose& q2 = plan.arm2.poses[2].second;  // grasp
  run(0.6, 2, &a2);
  run(0.6, 2, &p2);
  run(0.6, 2, &q2);
  grip(2, true);
  run(0.6, 2, nullptr);
  grip(1, false);
  run(0.5, 1, nullptr);
  run(0.6, 1, &pose1("retreat"));
  run(1.0, 2, &plan.arm2.poses[3].second);  // arm 2 retreats with the object
  run(o.hold_s, 2, nullptr);
  // Held by arm 2: at the end of its hold the object touches arm 2's gripper and nothing else
  // (a centre-of-mass height would call an object that hangs low from arm 2's jaws dropped),
  // and it is above where it rested.
  const Eigen::Vector3d c = com();
  const std::array<int, 3> held = touching();
  r.handed_off = held[2] > 0 && held[0] == 0 && held[1] == 0 && c.z() > z0;
  if (!r.handed_off) {
    const std::array<int, 3> t = held;
    char b[256];
    std::snprintf(b, sizeof b, "hand-off failed: the object's centre of mass ended at height %.3f m, %.3f m from arm 2's jaws, touching %s", c.z(),
                  (c - at2.translation()).norm(),
                  t[1] && t[2] ? "both grippers" : t[1] ? "arm 1's gripper (it did not let go)" : t[2] ? "arm 2's gripper only" : t[0] ? "the table" : "nothing");
    r.note = b;
  }
  return r;
}

}  // namespace canomap
