#include "models/data/dataset_read.hpp"

#include <cctype>

#include "autograd/base/error.hpp"
#include "autograd/base/progress.hpp"
#include "mesh/decimate.hpp"
#include "mesh/io.hpp"
#include "mesh/topology.hpp"
#include "models/data/parallel_items.hpp"

namespace mg::data {

bool natural_less(const std::string& a, const std::string& b) {
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (std::isdigit((unsigned char)a[i]) && std::isdigit((unsigned char)b[j])) {
      size_t i0 = i, j0 = j;
      while (i0 < a.size() && a[i0] == '0') ++i0;
      while (j0 < b.size() && b[j0] == '0') ++j0;
      size_t i1 = i0, j1 = j0;
      while (i1 < a.size() && std::isdigit((unsigned char)a[i1])) ++i1;
      while (j1 < b.size() && std::isdigit((unsigned char)b[j1])) ++j1;
      if (i1 - i0 != j1 - j0) return i1 - i0 < j1 - j0;
      int c = a.compare(i0, i1 - i0, b, j0, j1 - j0);
      if (c != 0) return c < 0;
      i = i1;
      j = j1;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  if ((a.size() - i) != (b.size() - j)) return a.size() - i < b.size() - j;
  return a < b;
}

void read_dataset_meshes(FaceDataset& d, const DatasetOptions& o) {
  const int n = int(d.items.size());
  if (n == 0) throw Error(msg(d.root, ": no meshes found"));
  auto path = [&](int k) { return d.root + "/" + d.items[size_t(k)].file; };

  // The first mesh fixes the topology and, when asked, the vertex subset for everything.
  mesh::Mesh first = mesh::read_mesh(path(0));
  d.original_vertices = int(first.V.rows());
  mesh::Decimation dec;
  const bool decimating = o.vertices > 0 && o.vertices < first.V.rows();
  if (decimating) {
    dec = mesh::decimate(first.V, first.F, o.vertices);
    d.kept_vertices = dec.kept;
    d.F = dec.F;
  } else {
    d.F = first.F;
  }
  d.V.assign(size_t(n), mesh::Vertices());
  Progress progress("read " + d.layout, o.quiet);
  for_each_item(n, o.threads, progress, "mesh", [&](int k) {
    mesh::Mesh m;
    if (k == 0) {
      m = first;
    } else {
      // mesh::read_mesh goes through OpenMesh's IOManager, whose readers are process-wide
      // singletons with per-read state: parallel reads crash. Parse one file at a time; the
      // topology check and the decimation below still run in parallel.
      std::string error;  // an exception must not leave a critical section
#pragma omp critical(mg_openmesh_io)
      {
        try {
          m = mesh::read_mesh(path(k));
        } catch (const std::exception& e) { error = e.what(); }
      }
      if (!error.empty()) throw Error(error);
    }
    if (k > 0) mesh::require_same_topology(first, path(0), m, path(k));
    d.V[size_t(k)] = decimating ? mesh::apply_decimation(m.V, dec) : std::move(m.V);
  });
  progress.finish_line(msg(n, " meshes, ", d.original_vertices, " vertices",
                           decimating ? msg(" -> ", d.F.rows() ? dec.kept.size() : 0, " kept") : std::string()));
}

}  // namespace mg::data
