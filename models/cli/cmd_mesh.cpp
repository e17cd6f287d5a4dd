// meshgrad mesh info FILE: what a mesh file holds (counts, boundary, manifoldness, extent).
// meshgrad mesh sampling FILE [MESH ...]: COMA's hierarchy of FILE, and what it keeps of each MESH.
#include <cstdio>
#include <string>

#include "autograd/base/error.hpp"
#include "mesh/graph.hpp"
#include "mesh/io.hpp"
#include "mesh/metrics.hpp"
#include "mesh/sampling.hpp"
#include "mesh/topology.hpp"
#include "models/cli/args.hpp"

// A namespace of its own: the CLI is compiled as one unity file (models/CMakeLists.txt).
namespace cmd_mesh {
namespace {

const char* kUsage =
    "usage: meshgrad mesh info FILE [--no-validate]\n"
    "       meshgrad mesh sampling FILE [--factor 4] [--levels 4] [--out H.safetensors] [MESH ...]\n"
    "\n"
    "info prints vertices, faces, edges, connected components, boundary loops with their lengths,\n"
    "manifoldness, Euler characteristic, bounding box and mean edge length of FILE (.obj, .off, .ply).\n"
    "--no-validate reads a mesh that fails validation (zero-area or non-manifold faces) to inspect it.\n"
    "\n"
    "sampling builds the down-sampling hierarchy of COMA (docs/sampling.md) of FILE and prints each\n"
    "level's vertices, faces and boundary loops; --out saves it (the format of a coma run's\n"
    "RUN/hierarchy.safetensors). For each MESH of FILE's topology it prints what the hierarchy alone\n"
    "keeps: the mean vertex distance of U_0 .. U_(l-1) D_(l-1) .. D_0 x to x at every level l, for x\n"
    "its positions and for x its offsets from FILE (added back after the round trip).\n";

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

// M x for a CSR M and #cols by 3 positions x.
mg::mesh::Vertices apply(const mg::Csr<double>& M, const mg::mesh::Vertices& x) {
  mg::mesh::Vertices y = mg::mesh::Vertices::Zero(M.rows, 3);
  for (int64_t r = 0; r < M.rows; ++r)
    for (int64_t k = M.row_ptr[size_t(r)]; k < M.row_ptr[size_t(r) + 1]; ++k)
      y.row(r) += M.val[size_t(k)] * x.row(M.col[size_t(k)]);
  return y;
}

int sampling(mg::cli::Args& a) {
  mg::mesh::SamplingOptions o;
  o.factor = a.get_int32("--factor", o.factor);
  o.levels = a.get_int32("--levels", o.levels);
  const std::string out = a.get("--out", "");
  auto files = a.positionals();
  a.finish();
  if (files.empty()) throw mg::UsageError(mg::msg("meshgrad mesh sampling: expected FILE\n", kUsage));
  const mg::mesh::Mesh ref = mg::mesh::read_mesh(files[0]);
  const mg::mesh::MeshHierarchy h = mg::mesh::build_hierarchy(ref.V, ref.F, o);
  std::printf("level  vertices  faces  boundary loops\n");
  for (size_t l = 0; l < h.levels.size(); ++l) {
    auto t = mg::mesh::topology_report(int(h.levels[l].V.rows()), h.levels[l].F);
    std::printf("%5zu  %8lld  %5lld  %zu\n", l, (long long)h.levels[l].V.rows(), (long long)h.levels[l].F.rows(),
                t.boundary_loops.size());
  }
  if (!out.empty()) {
    mg::mesh::save_hierarchy(h, out);
    std::printf("hierarchy written to %s\n", out.c_str());
  }
  if (files.size() > 1) std::printf("\nmean vertex distance of the round trip through level l (units of the meshes)\n");
  for (size_t i = 1; i < files.size(); ++i) {
    const mg::mesh::Mesh m = mg::mesh::read_mesh(files[i]);
    mg::mesh::check_hierarchy_topology(h, m.V.rows(), m.F, files[i]);
    // The positions, and their offsets from FILE (what a network sees when FILE is the mean face).
    for (const bool offsets : {false, true}) {
      std::printf("%s %s", files[i].c_str(), offsets ? "offsets  " : "positions");
      mg::mesh::Vertices x = offsets ? mg::mesh::Vertices(m.V - ref.V) : m.V;
      for (size_t l = 0; l < h.down.size(); ++l) {
        x = apply(h.down[l], x);
        mg::mesh::Vertices back = x;
        for (size_t k = l + 1; k-- > 0;) back = apply(h.up[k], back);
        if (offsets) back += ref.V;
        std::printf("  %zu: %.4g", l + 1, mg::mesh::average_vertex_distance(back, m.V));
      }
      std::printf("\n");
    }
  }
  return 0;
}

int run(int argc, char** argv) {
  const std::string sub = mg::cli::Args::subcommand(argc, argv, {"info", "sampling"}, kUsage);
  if (sub.empty()) return 0;
  mg::cli::Args a(argc - 1, argv + 1, kUsage, "mesh " + sub);
  if (a.help()) return 0;
  return sub == "info" ? info(a) : sampling(a);
}

mg::cli::Command reg{"mesh", "inspect a mesh file: mesh info FILE, mesh sampling FILE [MESH ...]", run};

}  // namespace
}  // namespace cmd_mesh
