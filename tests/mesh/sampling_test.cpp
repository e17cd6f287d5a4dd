// COMA's sampling hierarchy (mesh/sampling.hpp): D U = I, U's closest points and affine
// reproduction, row sums, validity of every level, determinism across threads, the file.
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <string>

#include <doctest/doctest.h>
#include <omp.h>
#include <unistd.h>

#include "autograd/base/error.hpp"
#include "ict_dir.hpp"
#include "mesh/decimate.hpp"
#include "mesh/io.hpp"
#include "mesh/sampling.hpp"
#include "mesh/topology.hpp"
#include "mesh/validate.hpp"

using namespace mg::mesh;

namespace sampling_test {

std::string tmp(const std::string& name) { return "/tmp/meshgrad-sampling-" + std::to_string(::getpid()) + name; }

// The ICT face decimated to ~1000 vertices (the size the tests can afford), built once.
const Mesh& ict1000() {
  static const Mesh m = [] {
    const Mesh full = read_mesh(mg::test::kNeutral);
    const Decimation d = decimate_to_target(full.V, full.F, 1000);
    return Mesh{apply_decimation(full.V, d), d.F, {}};
  }();
  return m;
}

// Its hierarchy with 3 levels by 4 (1000 -> 250 -> 63 -> 16: a fourth level would keep 4 vertices).
const MeshHierarchy& ict_hierarchy() {
  static const MeshHierarchy h = build_hierarchy(ict1000().V, ict1000().F, {4, 3});
  return h;
}

// An icosahedron subdivided `times` times (each triangle into four), on the unit sphere: closed.
Mesh icosphere(int times) {
  const double t = (1 + std::sqrt(5.0)) / 2;
  Mesh m;
  m.V.resize(12, 3);
  m.V << -1, t, 0, 1, t, 0, -1, -t, 0, 1, -t, 0, 0, -1, t, 0, 1, t, 0, -1, -t, 0, 1, -t, t, 0, -1, t, 0, 1, -t, 0, -1,
      -t, 0, 1;
  m.F.resize(20, 3);
  m.F << 0, 11, 5, 0, 5, 1, 0, 1, 7, 0, 7, 10, 0, 10, 11, 1, 5, 9, 5, 11, 4, 11, 10, 2, 10, 7, 6, 7, 1, 8, 3, 9, 4, 3,
      4, 2, 3, 2, 6, 3, 6, 8, 3, 8, 9, 4, 9, 5, 2, 4, 11, 6, 2, 10, 8, 6, 7, 9, 8, 1;
  for (int s = 0; s < times; ++s) {
    std::vector<Eigen::RowVector3d> V;
    for (int v = 0; v < m.V.rows(); ++v) V.push_back(m.V.row(v));
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      V.push_back((V[a] + V[b]) / 2);
      return mid[key] = int(V.size()) - 1;
    };
    Faces F(4 * m.F.rows(), 3);
    for (int f = 0; f < m.F.rows(); ++f) {
      const int a = m.F(f, 0), b = m.F(f, 1), c = m.F(f, 2);
      const int ab = midpoint(a, b), bc = midpoint(b, c), ca = midpoint(c, a);
      F.row(4 * f) << a, ab, ca;
      F.row(4 * f + 1) << b, bc, ab;
      F.row(4 * f + 2) << c, ca, bc;
      F.row(4 * f + 3) << ab, bc, ca;
    }
    m.V.resize(long(V.size()), 3);
    for (size_t v = 0; v < V.size(); ++v) m.V.row(long(v)) = V[v];
    m.F = F;
  }
  m.V.rowwise().normalize();
  return m;
}

// An n x n flat grid in z = 0 with jittered interior vertices (so the triangles are not all alike).
Mesh flat_grid(int n) {
  Mesh m;
  m.V.resize(n * n, 3);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> jitter(-0.25, 0.25);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const bool inside = i > 0 && j > 0 && i < n - 1 && j < n - 1;
      m.V.row(i * n + j) << j + (inside ? jitter(rng) : 0), i + (inside ? jitter(rng) : 0), 0;
    }
  m.F.resize(2 * (n - 1) * (n - 1), 3);
  int f = 0;
  for (int i = 0; i + 1 < n; ++i)
    for (int j = 0; j + 1 < n; ++j) {
      const int a = i * n + j, b = a + 1, c = a + n, d = c + 1;
      if ((i + j) % 2) {
        m.F.row(f++) << a, b, d;
        m.F.row(f++) << a, d, c;
      } else {
        m.F.row(f++) << a, b, c;
        m.F.row(f++) << b, d, c;
      }
    }
  return m;
}

Eigen::VectorXd apply(const mg::Csr<double>& A, const Eigen::VectorXd& x) {
  Eigen::VectorXd y = Eigen::VectorXd::Zero(A.rows);
  for (int64_t r = 0; r < A.rows; ++r)
    for (int64_t k = A.row_ptr[r]; k < A.row_ptr[r + 1]; ++k) y[r] += A.val[k] * x[A.col[k]];
  return y;
}

template <typename T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

bool same_csr(const mg::Csr<double>& a, const mg::Csr<double>& b) {
  return a.rows == b.rows && a.cols == b.cols && a.row_ptr == b.row_ptr && a.col == b.col && same_bits(a.val, b.val);
}

bool same_hierarchy(const MeshHierarchy& a, const MeshHierarchy& b) {
  if (a.factor != b.factor || a.levels.size() != b.levels.size() || a.kept != b.kept) return false;
  for (size_t l = 0; l < a.levels.size(); ++l) {
    const MeshLevel &p = a.levels[l], &q = b.levels[l];
    if (p.V.rows() != q.V.rows() || p.F.rows() != q.F.rows() || p.F != q.F ||
        std::memcmp(p.V.data(), q.V.data(), sizeof(double) * size_t(p.V.size())) != 0)
      return false;
  }
  for (size_t l = 0; l < a.down.size(); ++l)
    if (!same_csr(a.down[l], b.down[l]) || !same_csr(a.up[l], b.up[l])) return false;
  return a.down.size() == b.down.size() && a.up.size() == b.up.size();
}

// The distance from p to triangle (a, b, c), computed unlike the library (plane projection when it
// falls inside, else the nearest of the three edges), to check its closest points against.
double distance_to_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                            const Eigen::Vector3d& c) {
  Eigen::Matrix<double, 3, 2> E;
  E << b - a, c - a;
  const Eigen::Vector2d st = (E.transpose() * E).ldlt().solve(E.transpose() * (p - a));
  if (st[0] >= 0 && st[1] >= 0 && st[0] + st[1] <= 1) return (p - a - E * st).norm();
  auto segment = [&](const Eigen::Vector3d& u, const Eigen::Vector3d& v) {
    const double s = std::clamp((p - u).dot(v - u) / (v - u).squaredNorm(), 0.0, 1.0);
    return (p - u - s * (v - u)).norm();
  };
  return std::min({segment(a, b), segment(b, c), segment(c, a)});
}

// The test cases live in the namespace too: unqualified names find these helpers, not a
// neighbour's of the same name in the unity build.

TEST_CASE("sampling: D U reproduces a coarse signal exactly, D rows are one-hot and U rows sum to 1") {
  const MeshHierarchy& h = ict_hierarchy();
  REQUIRE(h.levels.size() == 4);
  std::mt19937 rng(3);
  std::normal_distribution<double> normal;
  for (size_t l = 0; l + 1 < h.levels.size(); ++l) {
    const mg::Csr<double>&D = h.down[l], &U = h.up[l];
    const int64_t n = h.levels[l].V.rows(), c = h.levels[l + 1].V.rows();
    REQUIRE(D.rows == c);
    REQUIRE(D.cols == n);
    REQUIRE(U.rows == n);
    REQUIRE(U.cols == c);
    D.validate();
    U.validate();
    Eigen::VectorXd x(c);
    for (int64_t k = 0; k < c; ++k) x[k] = normal(rng);
    CHECK((apply(D, apply(U, x)).array() == x.array()).all());  // exactly
    for (int64_t k = 0; k < c; ++k) {
      REQUIRE(D.row_ptr[k + 1] - D.row_ptr[k] == 1);
      CHECK(D.col[D.row_ptr[k]] == h.kept[l][k]);
      CHECK(D.val[D.row_ptr[k]] == 1.0);
    }
    double worst = 0;
    int64_t interpolated = 0;
    for (int64_t i = 0; i < n; ++i) {
      double sum = 0;
      for (int64_t k = U.row_ptr[i]; k < U.row_ptr[i + 1]; ++k) {
        CHECK(U.val[k] > 0);
        CHECK(U.val[k] <= 1);
        sum += U.val[k];
      }
      interpolated += U.row_ptr[i + 1] - U.row_ptr[i] > 1;
      worst = std::max(worst, std::abs(sum - 1));
    }
    CHECK(worst <= 1e-14);
    CHECK(interpolated > (n - c) / 2);  // most dropped vertices land inside a triangle or on an edge
  }
}

TEST_CASE("sampling: U reproduces an affine field exactly on a flat grid") {
  const Mesh g = flat_grid(25);
  const MeshHierarchy h = build_hierarchy(g.V, g.F, {2, 2});
  auto field = [](const Vertices& V) -> Eigen::VectorXd {
    return (0.3 + 1.7 * V.col(0).array() - 2.1 * V.col(1).array() + 0.5 * V.col(2).array()).matrix();
  };
  for (size_t l = 0; l + 1 < h.levels.size(); ++l) {
    const Eigen::VectorXd fine = field(h.levels[l].V), coarse = field(h.levels[l + 1].V);
    const double err = (apply(h.up[l], coarse) - fine).cwiseAbs().maxCoeff();
    MESSAGE("level " << l << " -> " << l + 1 << ": " << h.levels[l + 1].V.rows() << " vertices, error " << err);
    CHECK(err <= 1e-12);
  }
}

TEST_CASE(
    "sampling: on the ICT face U of the coarse positions is each fine vertex's closest point on the coarse mesh") {
  const MeshHierarchy& h = ict_hierarchy();
  for (size_t l = 0; l + 1 < h.levels.size(); ++l) {
    const Vertices &fine = h.levels[l].V, &coarse = h.levels[l + 1].V;
    const Faces& F = h.levels[l + 1].F;
    std::set<std::set<int>> faces;
    for (int f = 0; f < F.rows(); ++f) faces.insert({F(f, 0), F(f, 1), F(f, 2)});
    const mg::Csr<double>& U = h.up[l];
    int off_mesh = 0, not_closest = 0;
    for (int64_t i = 0; i < fine.rows(); ++i) {
      Eigen::Vector3d q = Eigen::Vector3d::Zero();
      std::set<int> support;
      for (int64_t k = U.row_ptr[i]; k < U.row_ptr[i + 1]; ++k) {
        q += U.val[k] * coarse.row(U.col[k]).transpose();
        support.insert(U.col[k]);
      }
      // q lies on the coarse mesh: its vertices are (part of) one coarse face.
      bool on_face = false;
      for (auto it = faces.begin(); !on_face && it != faces.end(); ++it)
        on_face = std::includes(it->begin(), it->end(), support.begin(), support.end());
      off_mesh += !on_face;
      const Eigen::Vector3d p = fine.row(i).transpose();
      double nearest = INFINITY;
      for (int f = 0; f < F.rows(); ++f)
        nearest =
            std::min(nearest, distance_to_triangle(p, coarse.row(F(f, 0)).transpose(), coarse.row(F(f, 1)).transpose(),
                                                   coarse.row(F(f, 2)).transpose()));
      not_closest += (p - q).norm() > nearest + 1e-12;
    }
    CHECK(off_mesh == 0);
    CHECK(not_closest == 0);
  }
}

TEST_CASE("sampling: a closed icosphere stays closed and manifold at every level, the open ICT face stays valid") {
  const Mesh s = icosphere(3);  // 642 vertices
  const MeshHierarchy h = build_hierarchy(s.V, s.F, {4, 3});
  for (const MeshLevel& m : h.levels) {
    const TopologyReport r = topology_report(int(m.V.rows()), m.F);
    MESSAGE("icosphere level: " << m.V.rows() << " vertices, " << m.F.rows() << " faces");
    CHECK(r.manifold());
    CHECK(r.boundary_loops.empty());  // every edge in exactly two faces
    CHECK(r.euler_characteristic() == 2);
    CHECK(r.isolated_vertices == 0);
    const auto defect = find_mesh_defect(m.V, m.F);  // degenerate faces, orientation
    CHECK_MESSAGE(!defect, (defect ? defect->message : ""));
  }
  const TopologyReport top = topology_report(int(ict1000().V.rows()), ict1000().F);
  for (const MeshLevel& m : ict_hierarchy().levels) {
    const auto defect = find_mesh_defect(m.V, m.F);
    CHECK_MESSAGE(!defect, (defect ? defect->message : ""));
    const TopologyReport r = topology_report(int(m.V.rows()), m.F);
    CHECK(r.manifold());
    CHECK(r.components == 1);
    CHECK(r.isolated_vertices == 0);
    CHECK(r.boundary_loops.size() == top.boundary_loops.size());  // no hole closes
  }
}

TEST_CASE("sampling: the hierarchy is bit-identical across runs and for 1 and 2 threads") {
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  const MeshHierarchy one = build_hierarchy(ict1000().V, ict1000().F, {4, 3});
  omp_set_num_threads(2);
  const MeshHierarchy two = build_hierarchy(ict1000().V, ict1000().F, {4, 3});
  omp_set_num_threads(threads);
  CHECK(same_hierarchy(one, two));
  CHECK(same_hierarchy(one, ict_hierarchy()));
}

TEST_CASE("sampling: every level keeps ceil(V / factor) vertices, the kept ones ascending") {
  const MeshHierarchy& h = ict_hierarchy();
  CHECK(h.factor == 4);
  for (size_t l = 0; l + 1 < h.levels.size(); ++l) {
    const int64_t n = h.levels[l].V.rows();
    MESSAGE("level " << l + 1 << ": " << h.levels[l + 1].V.rows() << " of " << n);
    CHECK(h.levels[l + 1].V.rows() == (n + 3) / 4);
    REQUIRE(int64_t(h.kept[l].size()) == h.levels[l + 1].V.rows());
    for (size_t k = 0; k < h.kept[l].size(); ++k) {
      if (k) CHECK(h.kept[l][k] > h.kept[l][k - 1]);
      CHECK(h.levels[l + 1].V.row(long(k)) == h.levels[l].V.row(h.kept[l][k]));
    }
  }
  const Mesh s = icosphere(2);  // 162 vertices, by 3: 54, 18
  const MeshHierarchy g = build_hierarchy(s.V, s.F, {3, 2});
  CHECK(g.levels[1].V.rows() == 54);
  CHECK(g.levels[2].V.rows() == 18);
  // A fourth level by 4 would keep exactly 4 vertices: allowed by the options, out of the decimater's reach.
  CHECK_THROWS_WITH_AS(build_hierarchy(ict1000().V, ict1000().F, {4, 4}),
                       doctest::Contains("sampling: level 4 (target 4 of 16 vertices)"), mg::Error);
}

TEST_CASE("sampling: save and load round-trip bit-identically") {
  const std::string path = tmp("-roundtrip.safetensors");
  save_hierarchy(ict_hierarchy(), path);
  const MeshHierarchy back = load_hierarchy(path);
  CHECK(same_hierarchy(back, ict_hierarchy()));
  std::remove(path.c_str());
}

TEST_CASE("sampling: a truncated or inconsistent file and a topology mismatch are errors naming the file and field") {
  const MeshHierarchy& h = ict_hierarchy();
  const std::string path = tmp("-bad.safetensors");
  save_hierarchy(h, path);
  std::string bytes;
  {
    std::ifstream in(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  std::ofstream(path, std::ios::binary | std::ios::trunc).write(bytes.data(), long(bytes.size() - 100));
  CHECK_THROWS_WITH_AS(load_hierarchy(path), doctest::Contains((path + ": tensor").c_str()), mg::Error);
  CHECK_THROWS_WITH_AS(load_hierarchy(path), doctest::Contains("truncated"), mg::Error);

  MeshHierarchy bad = h;
  bad.up[1].val[bad.up[1].row_ptr[7]] *= 0.5;  // row 7 of U_1 no longer sums to 1 (or stops being one-hot)
  save_hierarchy(bad, path);
  CHECK_THROWS_WITH_AS(load_hierarchy(path), doctest::Contains((path + ": up1 row 7").c_str()), mg::Error);
  bad = h;
  bad.kept[2][3] = bad.kept[2][2];
  save_hierarchy(bad, path);
  CHECK_THROWS_WITH_AS(load_hierarchy(path), doctest::Contains((path + ": kept2[3]").c_str()), mg::Error);
  bad = h;
  bad.levels[1].F(5, 2) = int(bad.levels[1].V.rows());
  save_hierarchy(bad, path);
  CHECK_THROWS_WITH_AS(load_hierarchy(path),
                       doctest::Contains((path + ": level1.F has a vertex index outside").c_str()), mg::Error);
  std::remove(path.c_str());

  const int64_t n = h.levels[0].V.rows();
  Faces F = h.levels[0].F;
  check_hierarchy_topology(h, n, F, "dataset.json");  // the same topology: no error
  CHECK_THROWS_WITH_AS(
      check_hierarchy_topology(h, n + 1, F, "dataset.json"),
      doctest::Contains(
          ("dataset.json: vertex count " + std::to_string(n + 1) + ", expected " + std::to_string(n)).c_str()),
      mg::Error);
  std::swap(F(3, 0), F(3, 1));
  CHECK_THROWS_WITH_AS(check_hierarchy_topology(h, n, F, "dataset.json"), doctest::Contains("dataset.json: face 3 is"),
                       mg::Error);
  CHECK_THROWS_WITH_AS(check_hierarchy_topology(h, n, F.topRows(10), "dataset.json"),
                       doctest::Contains("dataset.json: face count 10, expected"), mg::Error);
}

TEST_CASE("sampling: bad options are usage errors, a non-finite position an error") {
  const Mesh s = icosphere(0);  // 12 vertices
  CHECK_THROWS_WITH_AS(build_hierarchy(s.V, s.F, {1, 2}), "sampling.factor = 1, expected at least 2", mg::UsageError);
  CHECK_THROWS_WITH_AS(build_hierarchy(s.V, s.F, {4, 0}), "sampling.levels = 0, expected at least 1", mg::UsageError);
  CHECK_THROWS_WITH_AS(build_hierarchy(s.V, s.F, {2, 2}),
                       "sampling: level 2 would keep 3 vertices of 6, expected at least 4", mg::UsageError);
  Vertices V = s.V;
  V(5, 1) = NAN;
  CHECK_THROWS_WITH_AS(build_hierarchy(V, s.F, {2, 1}), doctest::Contains("vertex 5 has a non-finite position"),
                       mg::Error);
  try {
    build_hierarchy(V, s.F, {2, 1});
  } catch (const mg::UsageError&) {
    FAIL("a NaN position is a data error, not a usage error");
  } catch (const mg::Error&) {}
}

}  // namespace sampling_test
