// prepare on real meshes the other tests do not use: every closed mesh of 2K-60K vertices in
// libcgal-demo's data set and in assimp-testmodels. Each one's eigensolve runs at prepare's
// default size (25K vertices, K = 256) and is checked by its explicit residual and its
// M-orthonormality, a subset against Spectra's Lanczos; each one is also prepared whole (a small
// canonical size, so that the all-pairs geodesics fit in CI) and its bundle checked: one closed
// piece, every geodesic finite. bench/prepare_corpus.py runs the whole corpus at the defaults and
// times it against SciPy (docs/prepare.md). And every file of assimp-testmodels, format by format:
// a bundle of one connected piece with finite geodesics, or one clear error naming the file.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "../../prepare/src/steps.hpp"
#include "canomap/core/bundle.hpp"
#include "canomap/core/error.hpp"
#include "canomap/core/mesh_io.hpp"
#include "canomap/prepare/laplacian.hpp"
#include "canomap/prepare/lbo.hpp"
#include "canomap/prepare/mesh_cleanup.hpp"
#include "canomap/prepare/prepare.hpp"
#include "test_meshes.hpp"

namespace canomap {
namespace {

struct CorpusMesh {
  const char* source;  // "cgal" or "assimp"
  const char* path;    // under the source's folder
  bool reference;      // also solved by Spectra and compared
};

// Closed (no boundary edge) after welding, 2K-60K vertices: bench/mesh_corpus's survey of the two
// packages (CorpusList.IsCurrent checks the libcgal-demo part). In several pieces, so wrapped:
// bones (26 touching pieces), knot2 (two linked rings apart: alpha grows until the wrap joins them).
// Left out: assimp's NFF scenes (4 to 15 separate spheres: scenes, not objects; prepare_corpus.py
// runs them).
const CorpusMesh kCorpus[] = {
    {"cgal", "anchor_dense.off", false},  {"cgal", "armadillo.off", false},     {"cgal", "bear.off", false},
    {"cgal", "bear_bis.off", false},      {"cgal", "blobby.off", true},         {"cgal", "bones.off", false},
    {"cgal", "bull.off", false},          {"cgal", "bunny00.off", false},       {"cgal", "camel.off", false},
    {"cgal", "cheese.off", false},        {"cgal", "cow.off", true},            {"cgal", "dino.off", false},
    {"cgal", "diplodocus.off", false},    {"cgal", "elephant.off", true},       {"cgal", "fandisk.off", false},
    {"cgal", "fandisk_large.off", false}, {"cgal", "femur.off", false},         {"cgal", "homer.off", false},
    {"cgal", "knot.off", false},          {"cgal", "knot1.off", false},         {"cgal", "knot2.off", false},
    {"cgal", "man.off", false},           {"cgal", "refined_elephant.off", false}, {"cgal", "retinal.off", false},
    {"cgal", "rotor_small.off", true},    {"cgal", "triceratops.off", true},    {"cgal", "turbine.off", false},
    {"assimp", "AC/SphereWithLight.ac", false}, {"assimp", "AC/SphereWithLightUvScaling4X.ac", false},
    {"assimp", "Collada/duck.dae", false},      {"assimp", "BLEND/HUMAN.blend", true},
    {"assimp", "BLEND/TorusLightsCams_250_compressed.blend", false},
};

void PrintTo(const CorpusMesh& m, std::ostream* os) { *os << m.source << ":" << m.path; }  // test names in ctest's log

std::filesystem::path pathOf(const CorpusMesh& m) {
  return (std::string(m.source) == "cgal" ? test::cgalMeshDir() : test::assimpModelDir()) / m.path;
}

std::string testName(const testing::TestParamInfo<CorpusMesh>& info) {
  std::string name = std::string(info.param.source) + "_" + info.param.path;
  for (char& c : name) if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return name;
}

// The welded scan at 0.3 m across, as `prepare --diameter 0.3` makes it.
TriangleMesh weldedScan(const std::filesystem::path& path, TopologyReport* topology) {
  WeldedMesh welded = detail::cleanAndWeld(loadMesh(path), 1e-6, path).welded;
  welded.mesh.vertices *= 0.3 / vertexDiameter(welded.mesh.vertices);
  *topology = analyzeTopology(welded.mesh.vertexCount(), welded.mesh.faces);
  return welded.mesh;
}

class Corpus : public testing::TestWithParam<CorpusMesh> {};

TEST_P(Corpus, EigensolveAtTheDefaultSizeMeetsItsResidual) {
  TopologyReport topology;
  const TriangleMesh welded = weldedScan(pathOf(GetParam()), &topology);
  EXPECT_EQ(topology.boundary_edges, 0);
  ASSERT_GE(topology.vertices, 2000);
  const PrepareOptions defaults;
  const detail::CanonicalSurface surface =
      detail::canonicalSurface(welded, topology, boundingBoxDiagonal(welded.vertices), defaults, pathOf(GetParam()));
  const Laplacian lap = buildLaplacian(surface.mesh.vertices, surface.mesh.faces);
  LboOptions options;  // Auto: the block solver, Spectra if it stagnates
  const LboBasis lbo = computeLbo(lap, options);
  ASSERT_EQ(lbo.eigenvalues.size(), 256);
  std::printf("%s: %lld vertices%s, %s in %d restarts, residual %.2g (floor %.2g)%s\n", GetParam().path, (long long)lap.vertexCount(),
              surface.wrapped ? " (wrap)" : "", lbo.solver.c_str(), lbo.iterations, lbo.max_residual, lbo.attainable_residual,
              lbo.fallback.empty() ? "" : (" after: " + lbo.fallback).c_str());
  // The block solver's own criterion; Spectra's Ritz criterion is looser in these terms.
  EXPECT_LE(lbo.max_residual, std::max(lbo.fallback.empty() ? options.block_tolerance : 1e-6, lbo.attainable_residual));
  const Eigen::MatrixXd gram = lbo.basis.transpose() * lap.mass.asDiagonal() * lbo.basis;
  EXPECT_LT((gram - Eigen::MatrixXd::Identity(256, 256)).cwiseAbs().maxCoeff(), 1e-8);
  for (int k = 1; k < 256; ++k) EXPECT_LE(lbo.eigenvalues[k - 1], lbo.eigenvalues[k]);
  EXPECT_LT(std::abs(lbo.eigenvalues[0]), 1e-6 * lbo.eigenvalues[1]);  // one connected surface: one zero eigenvalue
  if (GetParam().reference) {
    options.solver = EigenSolverKind::Spectra;
    const LboBasis spectra = computeLbo(lap, options);
    double worst = 0;
    for (int k = 1; k < 256; ++k)
      worst = std::max(worst, std::abs(lbo.eigenvalues[k] - spectra.eigenvalues[k]) / spectra.eigenvalues[k]);
    std::printf("  eigenvalues vs Spectra: %.2e\n", worst);
    EXPECT_LT(worst, 1e-8);
  }
}

TEST_P(Corpus, PreparedBundleIsOneClosedPieceWithFiniteGeodesics) {
  const auto dir = test::scratchDir(std::string("corpus_") + testName({GetParam(), 0}));
  PrepareOptions o;
  o.target_diameter_m = 0.3;
  o.max_canonical_vertices = 1500;  // all-pairs geodesics in a second or two
  o.lbo_eigenpairs = 64;
  o.show_progress = false;
  prepareObject(pathOf(GetParam()), dir / "bundle", o);
  const ObjectBundle bundle = ObjectBundle::open(dir / "bundle", true);
  const TriangleMesh mesh = bundle.canonicalMesh();
  const TopologyReport t = analyzeTopology(mesh.vertexCount(), mesh.faces);
  EXPECT_EQ(t.components, 1);
  EXPECT_EQ(t.boundary_edges, 0);
  EXPECT_EQ(test::infiniteGeodesics(dir / "bundle"), 0);
  std::filesystem::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(RealMeshes, Corpus, testing::ValuesIn(kCorpus), testName);

// The libcgal-demo part of kCorpus is every closed mesh of 2K-60K vertices the package ships.
TEST(CorpusList, IsCurrent) {
  std::set<std::string> listed, found;
  for (const CorpusMesh& m : kCorpus)
    if (std::string(m.source) == "cgal") listed.insert(m.path);
  for (const auto& entry : std::filesystem::directory_iterator(test::cgalMeshDir())) {
    try {
      TopologyReport t;
      weldedScan(entry.path(), &t);
      if (t.vertices >= 2000 && t.vertices <= 60000 && t.boundary_edges == 0) found.insert(entry.path().filename().string());
    } catch (const std::exception&) {
    }
  }
  EXPECT_EQ(listed, found);
}


// Every file of assimp-testmodels, one test per format folder: prepare (small sizes, a coarse wrap,
// so that all ~440 fit in CI) either makes a bundle whose canonical mesh is one connected closed
// piece with every geodesic finite, or throws one canomap error on one line that names the file
// and leaves nothing behind (the CLI prints it as its one line; tests/cli/bad_inputs.sh).
class AssimpModels : public testing::TestWithParam<std::string> {};

bool isModelFile(const std::filesystem::path& p) {
  static const std::set<std::string> not_models = {".png", ".jpg", ".jpeg", ".bmp", ".tga", ".txt", ".mtl", ".bin", ".dds", ".gif",
                                                   ".tif", ".tiff", ".pdf", ".md", ".html", ".xml", ".ini", ".exr", ".hdr", ".ktx",
                                                   ".ktx2", ".skel", ".material", ".py", ".json", ".bvh", ".pk3", ".shader", ".glsl"};
  std::string ext = p.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return !not_models.count(ext);
}

TEST_P(AssimpModels, EachPreparesIntoOneConnectedPieceOrFailsWithOneClearError) {
  const auto root = test::assimpModelDir() / GetParam();
  const auto dir = test::scratchDir("assimp_" + testName({CorpusMesh{"assimp", GetParam().c_str(), false}, 0}));
  std::vector<std::filesystem::path> files;
  if (std::filesystem::is_regular_file(root)) files.push_back(root);
  else
    for (const auto& e : std::filesystem::recursive_directory_iterator(root))
      if (e.is_regular_file() && isModelFile(e.path())) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  PrepareOptions o;
  o.target_diameter_m = 0.3;
  o.max_canonical_vertices = 400;
  o.lbo_eigenpairs = 8;
  o.wrap_alpha = 0.03;
  o.show_progress = false;
  int prepared = 0, refused = 0;
  for (size_t i = 0; i < files.size(); ++i) {
    const auto out = dir / std::to_string(i);
    const std::string name = std::filesystem::relative(files[i], test::assimpModelDir()).string();
    try {
      prepareObject(files[i], out, o);
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(files[i].filename().string()), std::string::npos) << name << ": the error does not name the file: " << what;
      EXPECT_EQ(what.find('\n'), std::string::npos) << name << ": more than one line: " << what;
      EXPECT_FALSE(std::filesystem::exists(out) || std::filesystem::exists(out.string() + ".partial")) << name << ": left files behind";
      ++refused;
      continue;
    } catch (const std::exception& e) {
      ADD_FAILURE() << name << ": not a canomap error: " << e.what();
      continue;
    }
    ++prepared;
    const ObjectBundle bundle = ObjectBundle::open(out);
    const TriangleMesh mesh = bundle.canonicalMesh();
    EXPECT_EQ(connectedComponents(mesh.vertexCount(), mesh.faces).count, 1) << name;
    EXPECT_EQ(test::infiniteGeodesics(out), 0) << name;
    std::filesystem::remove_all(out);
  }
  std::printf("%s: %zu files, %d prepared into one piece, %d refused with one error\n", GetParam().c_str(), files.size(), prepared, refused);
}

std::vector<std::string> assimpFolders() {
  std::vector<std::string> folders;
  if (std::filesystem::is_directory(test::assimpModelDir()))
    for (const auto& e : std::filesystem::directory_iterator(test::assimpModelDir()))
      if (e.is_directory() || isModelFile(e.path())) folders.push_back(e.path().filename().string());
  std::sort(folders.begin(), folders.end());
  return folders;
}

INSTANTIATE_TEST_SUITE_P(AllFiles, AssimpModels, testing::ValuesIn(assimpFolders()), [](const testing::TestParamInfo<std::string>& info) {
  std::string name = info.param;
  for (char& c : name) if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return name;
});

}  // namespace
}  // namespace canomap
