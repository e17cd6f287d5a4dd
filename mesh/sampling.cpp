#include "mesh/sampling.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "autograd/base/error.hpp"
#include "layers/safetensors.hpp"
#include "mesh/decimate.hpp"
#include "mesh/validate.hpp"

namespace mg::mesh {
namespace {

using Vec3 = Eigen::Vector3d;

constexpr const char* kFormat = "meshgrad-mesh-hierarchy";

// The closest point of triangle (a, b, c) to p as barycentric coordinates (Ericson, Real-Time
// Collision Detection, §5.1.5): the Voronoi region of p (a vertex, an edge or the inside) decides
// which coordinates are zero, so a point outside gets its projection onto the nearest feature and
// never a negative coordinate. Returns the squared distance.
double closest_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c, double bary[3]) {
  auto set = [&](double u, double v, double w) {
    bary[0] = u, bary[1] = v, bary[2] = w;
    return (p - (u * a + v * b + w * c)).squaredNorm();
  };
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return set(1, 0, 0);
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return set(0, 1, 0);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return set(1 - v, v, 0);
  }
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return set(0, 0, 1);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return set(1 - w, 0, w);
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return set(0, 1 - w, w);
  }
  const double s = 1 / (va + vb + vc);
  const double v = std::clamp(vb * s, 0.0, 1.0), w = std::clamp(vc * s, 0.0, 1.0 - v);
  return set(1 - v - w, v, w);
}

std::string face_string(const Faces& F, int64_t f) { return msg("(", F(f, 0), ", ", F(f, 1), ", ", F(f, 2), ")"); }

}  // namespace

Csr<double> downsampling_matrix(int64_t n_fine, const std::vector<int>& kept) {
  std::vector<Csr<double>::Entry> e;
  e.reserve(kept.size());
  for (size_t k = 0; k < kept.size(); ++k) e.push_back({int64_t(k), kept[k], 1.0});
  return Csr<double>::from_entries(int64_t(kept.size()), n_fine, std::move(e), "sampling: D");
}

Csr<double> upsampling_matrix(const Vertices& fine, const Vertices& coarse, const Faces& coarse_F,
                              const std::vector<int>& kept) {
  const int64_t n = fine.rows(), m = coarse_F.rows();
  std::vector<int> coarse_of(size_t(n), -1);
  for (size_t k = 0; k < kept.size(); ++k) {
    if (kept[k] < 0 || kept[k] >= n) throw Error(msg("sampling: kept[", k, "] = ", kept[k], " is out of range"));
    coarse_of[size_t(kept[k])] = int(k);
  }
  if (m == 0) throw Error("sampling: the coarse mesh has no faces");
  if (coarse_F.minCoeff() < 0 || coarse_F.maxCoeff() >= coarse.rows())
    throw Error("sampling: a coarse face index is out of range");
  // The corners of every coarse triangle side by side, so the inner loop reads memory in order, and
  // a bounding sphere per triangle: a triangle whose sphere is farther than the best point so far is
  // skipped without the full test.
  std::vector<Vec3> corner(static_cast<size_t>(3 * m)), center(static_cast<size_t>(m));
  std::vector<double> radius(static_cast<size_t>(m));
  std::vector<int32_t> face_of(size_t(coarse.rows()), -1);  // one face around each coarse vertex
  for (int64_t f = 0; f < m; ++f) {
    for (int c = 0; c < 3; ++c) {
      corner[size_t(3 * f + c)] = coarse.row(coarse_F(f, c)).transpose();
      if (face_of[size_t(coarse_F(f, c))] < 0) face_of[size_t(coarse_F(f, c))] = int32_t(f);
    }
    center[f] = (corner[3 * f] + corner[3 * f + 1] + corner[3 * f + 2]) / 3;
    radius[f] =
        std::sqrt(std::max({(corner[3 * f] - center[f]).squaredNorm(), (corner[3 * f + 1] - center[f]).squaredNorm(),
                            (corner[3 * f + 2] - center[f]).squaredNorm()}));
  }

  // Each row is computed by one thread from its own vertex only, so the result does not depend on
  // the thread count or the schedule. The closest point is the least (squared distance, face index):
  // a tie goes to the lower face whatever order the faces are visited in, so the search starts at a
  // face around the nearest coarse vertex (a tight bound for the sphere test) and then sweeps all.
  std::vector<int32_t> best_face(size_t(n), -1);
  std::vector<double> best_bary(size_t(3 * n), 0.0);
#pragma omp parallel for schedule(dynamic, 64)
  for (int64_t i = 0; i < n; ++i) {
    if (coarse_of[size_t(i)] >= 0) continue;
    const Vec3 p = fine.row(i).transpose();
    double best = std::numeric_limits<double>::infinity(), bary[3];
    int32_t best_f = -1;
    auto visit = [&](int32_t f) {
      const double d = closest_on_triangle(p, corner[3 * f], corner[3 * f + 1], corner[3 * f + 2], bary);
      if (d < best || (d == best && f < best_f)) {
        best = d;
        best_f = f;
        std::copy(bary, bary + 3, &best_bary[size_t(3 * i)]);
      }
    };
    int64_t nearest = 0;
    double nearest_d = std::numeric_limits<double>::infinity();
    for (int64_t v = 0; v < coarse.rows(); ++v) {
      const double d = (coarse.row(v) - fine.row(i)).squaredNorm();
      if (d < nearest_d) nearest_d = d, nearest = v;
    }
    if (face_of[size_t(nearest)] >= 0) visit(face_of[size_t(nearest)]);
    for (int32_t f = 0; f < int32_t(m); ++f) {
      // Slack: the bound is rounded, so a face that may be as close as the best is never skipped.
      const double gap = (p - center[f]).norm() - radius[f];
      if (gap > 0 && gap * gap > best * (1 + 1e-9)) continue;
      visit(f);
    }
    best_face[size_t(i)] = best_f;
  }

  std::vector<Csr<double>::Entry> e;
  e.reserve(size_t(3 * n));
  for (int64_t i = 0; i < n; ++i) {
    if (coarse_of[size_t(i)] >= 0) {
      e.push_back({i, coarse_of[size_t(i)], 1.0});
      continue;
    }
    const int32_t f = best_face[size_t(i)];
    if (f < 0) throw Error(msg("sampling: fine vertex ", i, " has no closest coarse triangle (non-finite position?)"));
    for (int c = 0; c < 3; ++c)
      if (best_bary[size_t(3 * i + c)] != 0.0) e.push_back({i, coarse_F(f, c), best_bary[size_t(3 * i + c)]});
  }
  return Csr<double>::from_entries(n, coarse.rows(), std::move(e), "sampling: U");
}

// How far above ceil(n / factor) a level may stay when the mesh's boundary loops allow no fewer.
constexpr double kLevelSlack = 0.25;

MeshHierarchy build_hierarchy(const Vertices& V, const Faces& F, const SamplingOptions& options) {
  if (options.factor < 2) throw UsageError(msg("sampling.factor = ", options.factor, ", expected at least 2"));
  if (options.levels < 1) throw UsageError(msg("sampling.levels = ", options.levels, ", expected at least 1"));
  for (int64_t n = V.rows(), l = 1; l <= options.levels; ++l) {
    const int64_t next = (n + options.factor - 1) / options.factor;
    if (next < 4)
      throw UsageError(msg("sampling: level ", l, " would keep ", next, " vertices of ", n, ", expected at least 4"));
    n = next;
  }
  for (int64_t v = 0; v < V.rows(); ++v)
    if (!V.row(v).allFinite()) throw Error(msg("sampling: vertex ", v, " has a non-finite position"));
  validate_mesh(V, F, "sampling: the input mesh");

  MeshHierarchy h;
  h.factor = options.factor;
  h.levels.push_back({V, F});
  for (int l = 0; l < options.levels; ++l) {
    const MeshLevel& fine = h.levels.back();
    const int64_t n = fine.V.rows(), target = (n + options.factor - 1) / options.factor;
    // Boundaries: the default options lock every boundary vertex, so the outline and the eye and mouth
    // holes of a face survive exactly while that still reaches the target (the first level of the
    // ICT face does). Coarser levels need the loops coarsened too: decimate_to_target locks only
    // every k-th boundary vertex for the smallest k in a fixed list that reaches the target, the
    // others collapsing along their loop, so no hole closes and the choice is deterministic.
    // Tolerance 0: every level has exactly ceil(n / factor) vertices, as in COMA, where the mesh
    // allows it. A small coarse level of a mesh with several boundary loops may not (each loop keeps
    // at least three vertices, and the link condition keeps the loops apart): then the fewest that
    // the unlocked decimater reaches, if that is within kLevelSlack of the target.
    Decimation d;
    try {
      d = decimate_to_target(fine.V, fine.F, int(target), 0.0);
    } catch (const Error& e) {
      DecimateOptions unlocked;
      unlocked.boundary_stride = 0;
      d = decimate(fine.V, fine.F, int(target), unlocked);
      if (double(d.kept.size()) > double(target) * (1.0 + kLevelSlack))
        throw Error(msg("sampling: level ", l + 1, " (target ", target, " of ", n, " vertices): ", e.what()));
    }
    MeshLevel coarse{apply_decimation(fine.V, d), d.F};
    h.down.push_back(downsampling_matrix(n, d.kept));
    h.up.push_back(upsampling_matrix(fine.V, coarse.V, coarse.F, d.kept));
    h.kept.push_back(std::move(d.kept));
    h.levels.push_back(std::move(coarse));
  }
  return h;
}

void save_hierarchy(const MeshHierarchy& h, const std::string& path) {
  const size_t L = h.kept.size();
  if (h.levels.size() != L + 1 || h.down.size() != L || h.up.size() != L)
    throw Error(msg(path, ": cannot save an inconsistent sampling hierarchy (", h.levels.size(), " levels, ", L,
                    " kept lists, ", h.down.size(), " D, ", h.up.size(), " U)"));
  nn::SafetensorsWriter w;
  w.set_metadata("format", kFormat);
  w.set_metadata("version", "1");
  w.set_metadata("factor", std::to_string(h.factor));
  w.set_metadata("levels", std::to_string(L));
  for (size_t l = 0; l <= L; ++l) {
    const MeshLevel& m = h.levels[l];
    w.add<double>(msg("level", l, ".V"), {m.V.rows(), 3}, m.V.data());
    w.add<int32_t>(msg("level", l, ".F"), {m.F.rows(), 3}, m.F.data());
  }
  for (size_t l = 0; l < L; ++l) {
    w.add<int32_t>(msg("kept", l), {int64_t(h.kept[l].size())}, h.kept[l].data());
    for (const auto& [name, A] : {std::pair{"down", &h.down[l]}, std::pair{"up", &h.up[l]}}) {
      w.add<int64_t>(msg(name, l, ".row_ptr"), {int64_t(A->row_ptr.size())}, A->row_ptr.data());
      w.add<int32_t>(msg(name, l, ".col"), {int64_t(A->col.size())}, A->col.data());
      w.add<double>(msg(name, l, ".val"), {int64_t(A->val.size())}, A->val.data());
    }
  }
  w.write(path);
}

namespace {

// The shape of tensor `name`, which must have `rank` dimensions and, where `fixed` is not -1, those sizes.
std::vector<int64_t> shape_of(const nn::SafetensorsReader& r, const std::string& name, std::vector<int64_t> fixed) {
  const std::vector<int64_t>& s = r.entry(name).shape;
  bool ok = s.size() == fixed.size();
  for (size_t k = 0; ok && k < s.size(); ++k) ok = fixed[k] < 0 || s[k] == fixed[k];
  if (!ok)
    throw Error(msg(r.path(), ": tensor '", name, "' has shape ", nn::shape_string(s), ", expected ",
                    nn::shape_string(fixed), " (-1: any)"));
  return s;
}

int metadata_int(const nn::SafetensorsReader& r, const std::string& key, int lo, int hi) {
  const std::string& s = r.metadata(key);
  size_t used = 0;
  int v = 0;
  try {
    v = std::stoi(s, &used);
  } catch (const std::exception&) { used = 0; }
  if (used == 0 || used != s.size() || v < lo || v > hi)
    throw Error(
        msg(r.path(), ": metadata '", key, "' = '", printable(s), "', expected an integer in [", lo, ", ", hi, "]"));
  return v;
}

Csr<double> read_csr(const nn::SafetensorsReader& r, const std::string& name, int64_t rows, int64_t cols) {
  Csr<double> A;
  A.rows = rows, A.cols = cols;
  A.row_ptr.resize(size_t(rows + 1));
  r.read<int64_t>(name + ".row_ptr", {rows + 1}, A.row_ptr.data());
  const int64_t nnz = shape_of(r, name + ".col", {-1})[0];
  A.col.resize(size_t(nnz));
  A.val.resize(size_t(nnz));
  r.read<int32_t>(name + ".col", {nnz}, A.col.data());
  r.read<double>(name + ".val", {nnz}, A.val.data());
  A.validate((r.path() + ": " + name).c_str());
  return A;
}

}  // namespace

MeshHierarchy load_hierarchy(const std::string& path) {
  const nn::SafetensorsReader r(path);
  if (r.metadata("format") != kFormat)
    throw Error(msg(path, ": metadata 'format' = '", printable(r.metadata("format")), "', expected '", kFormat, "'"));
  metadata_int(r, "version", 1, 1);
  MeshHierarchy h;
  h.factor = metadata_int(r, "factor", 2, std::numeric_limits<int>::max());
  const int L = metadata_int(r, "levels", 1, 64);
  for (int l = 0; l <= L; ++l) {
    const std::string vn = msg("level", l, ".V"), fn = msg("level", l, ".F");
    MeshLevel m;
    m.V.resize(shape_of(r, vn, {-1, 3})[0], 3);
    m.F.resize(shape_of(r, fn, {-1, 3})[0], 3);
    r.read<double>(vn, {m.V.rows(), 3}, m.V.data());
    r.read<int32_t>(fn, {m.F.rows(), 3}, m.F.data());
    if (!m.V.allFinite()) throw Error(msg(path, ": ", vn, " has a non-finite position"));
    if (m.F.rows() == 0) throw Error(msg(path, ": ", fn, " has no faces"));
    if (m.F.minCoeff() < 0 || m.F.maxCoeff() >= m.V.rows())
      throw Error(msg(path, ": ", fn, " has a vertex index outside [0, ", m.V.rows(), ")"));
    if (l > 0 && m.V.rows() > h.levels.back().V.rows())
      throw Error(msg(path, ": ", vn, " has ", m.V.rows(), " vertices, more than level ", l - 1, "'s ",
                      h.levels.back().V.rows()));
    h.levels.push_back(std::move(m));
  }
  for (int l = 0; l < L; ++l) {
    const Vertices &fine = h.levels[l].V, &coarse = h.levels[l + 1].V;
    const int64_t n = fine.rows(), c = coarse.rows();
    const std::string kn = msg("kept", l);
    std::vector<int> kept(static_cast<size_t>(c));
    r.read<int32_t>(kn, {c}, kept.data());
    for (int64_t k = 0; k < c; ++k) {
      if (kept[k] < 0 || kept[k] >= n || (k > 0 && kept[k] <= kept[k - 1]))
        throw Error(msg(path, ": ", kn, "[", k, "] = ", kept[k], ", expected ascending indices in [0, ", n, ")"));
      if (coarse.row(k) != fine.row(kept[k]))
        throw Error(msg(path, ": level", l + 1, ".V row ", k, " is not level", l, ".V row ", kept[k], " (", kn, ")"));
    }
    Csr<double> D = read_csr(r, msg("down", l), c, n);
    for (int64_t k = 0; k < c; ++k)
      if (D.row_ptr[k + 1] - D.row_ptr[k] != 1 || D.col[D.row_ptr[k]] != kept[k] || D.val[D.row_ptr[k]] != 1.0)
        throw Error(msg(path, ": down", l, " row ", k, " is not one-hot on column kept", l, "[", k, "] = ", kept[k]));
    Csr<double> U = read_csr(r, msg("up", l), n, c);
    std::vector<int> coarse_of(size_t(n), -1);
    for (int64_t k = 0; k < c; ++k) coarse_of[kept[k]] = int(k);
    for (int64_t i = 0; i < n; ++i) {
      const int64_t b = U.row_ptr[i], e = U.row_ptr[i + 1];
      double sum = 0;
      for (int64_t k = b; k < e; ++k) {
        if (!(U.val[k] > 0 && U.val[k] <= 1))
          throw Error(msg(path, ": up", l, " row ", i, " has the value ", U.val[k], ", expected one in (0, 1]"));
        sum += U.val[k];
      }
      if (e - b < 1 || e - b > 3 || std::abs(sum - 1) > 1e-9)
        throw Error(msg(path, ": up", l, " row ", i, " has ", e - b, " entries summing to ", sum,
                        ", expected 1 to 3 barycentric coordinates summing to 1"));
      if (coarse_of[i] >= 0 && (e - b != 1 || U.col[b] != coarse_of[i] || U.val[b] != 1.0))
        throw Error(msg(path, ": up", l, " row ", i, " (a vertex level ", l + 1, " keeps) is not one-hot on column ",
                        coarse_of[i]));
    }
    h.kept.push_back(std::move(kept));
    h.down.push_back(std::move(D));
    h.up.push_back(std::move(U));
  }
  return h;
}

void check_hierarchy_topology(const MeshHierarchy& h, int64_t n_vertices, const Faces& F, const std::string& what) {
  if (h.levels.empty()) throw Error(msg(what, ": the sampling hierarchy has no levels"));
  const MeshLevel& top = h.levels[0];
  if (n_vertices != top.V.rows())
    throw Error(
        msg(what, ": vertex count ", n_vertices, ", expected ", top.V.rows(), " (level 0 of the sampling hierarchy)"));
  if (F.rows() != top.F.rows())
    throw Error(
        msg(what, ": face count ", F.rows(), ", expected ", top.F.rows(), " (level 0 of the sampling hierarchy)"));
  for (int64_t f = 0; f < F.rows(); ++f)
    if (F.row(f) != top.F.row(f))
      throw Error(msg(what, ": face ", f, " is ", face_string(F, f), ", expected ", face_string(top.F, f),
                      " (level 0 of the sampling hierarchy)"));
}

}  // namespace mg::mesh
