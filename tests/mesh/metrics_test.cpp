// E_avd, E_sed (paper eq. 7-8) and E_id / E_exp (docs/evaluation.md) against hand computations.
#include <cmath>

#include <doctest/doctest.h>

#include "autograd/base/error.hpp"
#include "mesh/metrics.hpp"
#include "mesh/spatial_edge_difference.hpp"

using namespace mg::mesh;

namespace {

// Unit square split along the diagonal 1-2: faces (0,1,2), (1,3,2).
void two_triangles(Vertices& V, Faces& F) {
  V.resize(4, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0;
  F.resize(2, 3);
  F << 0, 1, 2, 1, 3, 2;
}

}  // namespace

TEST_CASE("metrics: E_avd and E_sed on two triangles match the hand computation") {
  Vertices V, W;
  Faces F;
  two_triangles(V, F);
  W = V;
  W(3, 2) = 1.0;  // lift vertex 3 by 1: edges 1-3 and 2-3 grow from 1 to √2, the others keep their length
  CHECK(average_vertex_distance(V, W) == doctest::Approx(0.25).epsilon(1e-15));

  // ed = a on edges 1-3, 2-3 and 0 elsewhere. Vertices 0 and 3 see one value on all their edges
  // (σ = 0). Vertex 1 has edges 0-1 (l = 1, ed 0), 1-2 (l = √2, ed 0), 1-3 (l = 1, ed a);
  // vertex 2 is its mirror image.
  const double r2 = std::sqrt(2.0), a = r2 - 1.0, w = 2.0 + r2;
  const double m = a / w;                                                     // ēd(v_1)
  const double s1 = std::sqrt(((1.0 + r2) * m * m + (a - m) * (a - m)) / w);  // σ(v_1) ≈ 0.188504
  const SpatialEdgeDifference sed = spatial_edge_difference(V, W, F);
  CHECK(sed.sigma(0) == doctest::Approx(0.0));
  CHECK(sed.sigma(1) == doctest::Approx(s1).epsilon(1e-14));
  CHECK(sed.sigma(2) == doctest::Approx(s1).epsilon(1e-14));
  CHECK(sed.sigma(3) == doctest::Approx(0.0));
  CHECK(sed.mean == doctest::Approx(s1 / 2.0).epsilon(1e-14));  // ≈ 0.094252
  CHECK(sed.mean == doctest::Approx(0.094252).epsilon(1e-5));
}

TEST_CASE("metrics: E_sed is 0 for the mesh itself and for a uniformly scaled copy, not for a shear") {
  Vertices V, W;
  Faces F;
  two_triangles(V, F);
  V(3, 2) = 0.3;  // non-planar, so the scaled copy is not a special case
  CHECK(spatial_edge_difference(V, V, F).mean == 0.0);
  W = 2.5 * V;
  W.rowwise() += Eigen::RowVector3d(4, -1, 7);
  const SpatialEdgeDifference sed = spatial_edge_difference(V, W, F);
  for (long v = 0; v < sed.sigma.size(); ++v) CHECK(std::abs(sed.sigma(v)) < 1e-14);
  CHECK(average_vertex_distance(V, W) > 1.0);  // E_avd does see the scaling
  W = V;
  W.col(0) += 0.5 * V.col(1);  // shear: edge lengths change non-uniformly
  CHECK(spatial_edge_difference(V, W, F).mean > 1e-3);
}

TEST_CASE("metrics: E_sed and E_avd reject bad input") {
  Vertices V, W;
  Faces F;
  two_triangles(V, F);
  W = V.topRows(3);
  CHECK_THROWS_WITH_AS(average_vertex_distance(V, W), doctest::Contains("4 vertices"), mg::Error);
  CHECK_THROWS_WITH_AS(spatial_edge_difference(V, W, F), doctest::Contains("reconstruction has 3"), mg::Error);
  Faces G = F;
  G(1, 1) = 9;
  CHECK_THROWS_WITH_AS(spatial_edge_difference(V, V, G), doctest::Contains("face 1"), mg::Error);
  W = V;
  W.row(3) = W.row(1);  // edge 1-3 has zero length in the original
  CHECK_THROWS_WITH_AS(spatial_edge_difference(W, V, F), doctest::Contains("edge (1, 3)"), mg::Error);
}

TEST_CASE("metrics: E_id / E_exp spread of constructed groups") {
  Vertices base(2, 3);
  base << 0, 0, 0, 1, 2, 3;
  // Group 0: a copy shifted by (2, 0, 0): every vertex is 1 from the mean -> spread 1.
  Vertices shifted = base;
  shifted.col(0).array() += 2.0;
  // Group 1: vertex 0 at z = 0, 0, 3 (mean 1, distances 1, 1, 2 -> RMS √2); vertex 1 fixed -> spread √2 / 2.
  Vertices up = base;
  up(0, 2) = 3.0;
  const std::vector<std::vector<Vertices>> groups = {{base, shifted}, {base, base, up}};
  CHECK(group_vertex_spread(groups[0]) == doctest::Approx(1.0).epsilon(1e-15));
  const GroupSpread e = decomposition_error(groups);
  REQUIRE(e.per_group.size() == 2);
  CHECK(e.per_group[0] == doctest::Approx(1.0).epsilon(1e-15));
  CHECK(e.per_group[1] == doctest::Approx(std::sqrt(2.0) / 2.0).epsilon(1e-15));
  CHECK(e.mean == doctest::Approx((1.0 + std::sqrt(2.0) / 2.0) / 2.0).epsilon(1e-15));
  CHECK(group_vertex_spread({base}) == 0.0);  // one mesh has no spread

  CHECK_THROWS_WITH_AS(decomposition_error({{base}, {}}), doctest::Contains("group 1"), mg::Error);
  CHECK_THROWS_WITH_AS(group_vertex_spread({base, base.topRows(1)}), doctest::Contains("mesh 1"), mg::Error);
}

TEST_CASE("metrics: mean and median of a set") {
  CHECK(mean_of({1.0, 2.0, 6.0}) == doctest::Approx(3.0));
  CHECK(median_of({5.0, 1.0, 2.0}) == 2.0);
  CHECK(median_of({4.0, 1.0, 3.0, 2.0}) == 2.5);
  CHECK_THROWS_AS(mean_of({}), mg::Error);
  CHECK_THROWS_AS(median_of({}), mg::Error);
}

TEST_CASE("metrics: E_avd over a vertex subset counts only those vertices") {
  Vertices A = Vertices::Zero(4, 3), B = Vertices::Zero(4, 3);
  B(0, 0) = 1.0;                                                     // vertex 0 moves by 1
  B(3, 1) = 3.0;                                                     // vertex 3 by 3
  CHECK(average_vertex_distance(A, B, {}) == doctest::Approx(1.0));  // empty: all vertices
  CHECK(average_vertex_distance(A, B, {0, 1}) == doctest::Approx(0.5));
  CHECK(average_vertex_distance(A, B, {1, 2}) == 0.0);
  CHECK(average_vertex_distance(A, B, {0, 3}) == doctest::Approx(2.0));
  CHECK_THROWS_AS(average_vertex_distance(A, B, {0, 4}), mg::Error);
}
