// Lists meshes with the topology `prepare` sees after loading, clean-up and welding, one TSV row
// per file: the corpus scripts (tests/cli/prepare_corpus.sh, bench/run_prepare_corpus.sh) pick
// their meshes from it. Files that do not load get a row with the error.
// Usage: mesh_corpus FILE...
#include <cstdio>
#include <exception>

#include "../prepare/src/steps.hpp"
#include "canomap/prepare/mesh_cleanup.hpp"
#include "canomap/core/mesh_io.hpp"

int main(int argc, char** argv) {
  std::printf("file\tvertices\tfaces\tcomponents\tboundary_edges\tnon_manifold_edges\terror\n");
  for (int i = 1; i < argc; ++i) {
    try {
      const canomap::WeldedMesh welded = canomap::detail::cleanAndWeld(canomap::loadMesh(argv[i]), 1e-6, argv[i]).welded;
      const canomap::TopologyReport t = canomap::analyzeTopology(welded.mesh.vertexCount(), welded.mesh.faces);
      std::printf("%s\t%lld\t%lld\t%d\t%lld\t%lld\t\n", argv[i], (long long)t.vertices, (long long)t.faces,
                  t.components, (long long)t.boundary_edges, (long long)t.non_manifold_edges);
    } catch (const std::exception& e) {
      std::string what = e.what();
      for (char& c : what) if (c == '\t' || c == '\n') c = ' ';
      std::printf("%s\t\t\t\t\t\t%s\n", argv[i], what.c_str());
    }
  }
  return 0;
}
