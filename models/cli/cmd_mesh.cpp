// meshgrad mesh info FILE: what a mesh file holds (counts, boundary, manifoldness, extent).
#include <cstdio>
#include <string>

#include "autograd/base/error.hpp"
#include "mesh/graph.hpp"
#include "mesh/io.hpp"
#include "mesh/topology.hpp"
#include "models/cli/args.hpp"

// A namespace of its own: the CLI is compiled as one unity file (models/CMakeLists.txt).
namespace cmd_mesh {
namespace {

const char* kUsage =
    "usage: meshgrad mesh info FILE [--no-validate]\n"
    "\n"
    "Prints vertices, faces, edges, connected components, boundary loops with their lengths,\n"
    "manifoldness, Euler characteristic, bounding box and mean edge length of FILE (.obj, .off, .ply).\n"
    "--no-validate reads a mesh that fails validation (zero-area or non-manifold faces) to inspect it.\n";

int info(mg::cli::Args& a) {
  bool no_validate = a.flag("--no-validate");
  auto files = a.positionals();
  a.finish();
  if (files.size() != 1) throw mg::UsageError(mg::msg("meshgrad mesh info: expected one FILE\n", kUsage));
  mg::mesh::ReadOptions ro;
  ro.validate = !no_validate;
  mg::mesh::Mesh m = mg::mesh::read_mesh(files[0], ro);
  auto t = mg::mesh::topology_report(int(m.V.rows()), m.F);
  std::printf("file            %s\n", files[0].c_str());
  std::printf("vertices        %d (isolated %d)\n", t.vertices, t.isolated_vertices);
  std::printf("faces           %d\n", t.faces);
  std::printf("edges           %d\n", t.edges);
  std::printf("components      %d\n", t.components);
  std::printf("euler           %d\n", t.euler_characteristic());
  std::printf("boundary loops  %zu", t.boundary_loops.size());
  if (!t.boundary_loops.empty()) {
    std::printf(" (lengths");
    for (auto& l : t.boundary_loops) std::printf(" %zu", l.size());
    std::printf(")");
  }
  std::printf("\nmanifold        %s (non-manifold edges %d, vertices %d; misoriented edges %d)\n",
              t.manifold() ? "yes" : "no", t.nonmanifold_edges, t.nonmanifold_vertices, t.misoriented_edges);
  if (m.V.rows()) {
    Eigen::RowVector3d lo = m.V.colwise().minCoeff(), hi = m.V.colwise().maxCoeff();
    std::printf("bbox min        %.6g %.6g %.6g\nbbox max        %.6g %.6g %.6g\nbbox size       %.6g %.6g %.6g\n",
                lo(0), lo(1), lo(2), hi(0), hi(1), hi(2), hi(0) - lo(0), hi(1) - lo(1), hi(2) - lo(2));
  }
  // Mean over the unique edges (an interior edge belongs to two faces but counts once).
  auto A = mg::mesh::adjacency(int(m.V.rows()), m.F);
  double len = 0;
  int64_t edges = 0;
  for (int64_t i = 0; i < A.rows; ++i)
    for (int64_t k = A.row_ptr[i]; k < A.row_ptr[i + 1]; ++k)
      if (A.col[k] > i) len += (m.V.row(i) - m.V.row(A.col[k])).norm(), ++edges;
  std::printf("mean edge       %.6g\n", edges ? len / double(edges) : 0.0);
  std::printf("colours         %s\n", m.C.rows() ? "per vertex" : "none");
  return 0;
}

int run(int argc, char** argv) {
  if (mg::cli::Args::subcommand(argc, argv, {"info"}, kUsage).empty()) return 0;
  mg::cli::Args a(argc - 1, argv + 1, kUsage, "mesh info");
  if (a.help()) return 0;
  return info(a);
}

mg::cli::Command reg{"mesh", "inspect a mesh file: mesh info FILE", run};

}  // namespace
}  // namespace cmd_mesh
