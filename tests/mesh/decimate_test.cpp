// Decimation of the ICT face that keeps a vertex subset: validity, topology, boundaries, determinism.
#include <string>

#include <doctest/doctest.h>

#include "autograd/base/error.hpp"
#include "ict_dir.hpp"
#include "mesh/decimate.hpp"
#include "mesh/io.hpp"
#include "mesh/topology.hpp"
#include "mesh/validate.hpp"

using namespace mg::mesh;

namespace {

void check_reduced(const Mesh& full, const Decimation& d, int target) {
  const int n = static_cast<int>(d.kept.size());
  MESSAGE("target " << target << ": kept " << n << " vertices, " << d.F.rows() << " faces");
  CHECK(n <= target + 1);
  CHECK(n >= target * 9 / 10);
  for (int k = 0; k < n; ++k) {
    REQUIRE(d.kept[k] >= 0);
    REQUIRE(d.kept[k] < full.V.rows());
    if (k) REQUIRE(d.kept[k] > d.kept[k - 1]);  // strictly ascending
  }
  REQUIRE(d.F.minCoeff() >= 0);
  REQUIRE(d.F.maxCoeff() < n);
  const Vertices V = apply_decimation(full.V, d);
  CHECK(V.row(n - 1) == full.V.row(d.kept[n - 1]));  // positions are copied, never moved
  const auto defect = find_mesh_defect(V, d.F);      // zero-area faces, non-manifold edges, orientation
  CHECK_MESSAGE(!defect, (defect ? defect->message : ""));
  const TopologyReport full_report = topology_report(static_cast<int>(full.V.rows()), full.F);
  const TopologyReport r = topology_report(n, d.F);
  CHECK(r.manifold());
  CHECK(r.isolated_vertices == 0);
  CHECK(r.misoriented_edges == 0);
  CHECK(r.components == 1);
  // Boundary vertices are locked by default: the outline and the eye/mouth holes survive intact.
  CHECK(r.euler_characteristic() == full_report.euler_characteristic());
  REQUIRE(r.boundary_loops.size() == full_report.boundary_loops.size());
  for (size_t l = 0; l < r.boundary_loops.size(); ++l)
    CHECK(r.boundary_loops[l].size() == full_report.boundary_loops[l].size());
}

}  // namespace

TEST_CASE("decimate: the ICT face to ~1500 and ~2000 vertices is valid, connected and deterministic") {
  const Mesh full = read_mesh(mg::test::kNeutral);
  for (int target : {1500, 2000}) {
    const Decimation d = decimate(full.V, full.F, target);
    check_reduced(full, d, target);
    const Decimation again = decimate(full.V, full.F, target);
    CHECK(again.kept == d.kept);
    CHECK(again.F == d.F);
  }
}

TEST_CASE("decimate: boundary stride lets loops coarsen along themselves, keeping every k-th vertex") {
  const Mesh full = read_mesh(mg::test::kNeutral);
  DecimateOptions opt;
  opt.boundary_stride = 3;
  const Decimation d = decimate(full.V, full.F, 1500, opt);
  const Vertices V = apply_decimation(full.V, d);
  const auto defect = find_mesh_defect(V, d.F);
  CHECK_MESSAGE(!defect, (defect ? defect->message : ""));
  const TopologyReport full_report = topology_report(static_cast<int>(full.V.rows()), full.F);
  const TopologyReport r = topology_report(static_cast<int>(d.kept.size()), d.F);
  CHECK(r.manifold());
  CHECK(r.components == 1);
  REQUIRE(r.boundary_loops.size() == full_report.boundary_loops.size());  // no hole closes
  size_t full_boundary = 0, kept_boundary = 0;
  for (size_t l = 0; l < r.boundary_loops.size(); ++l) {
    full_boundary += full_report.boundary_loops[l].size();
    kept_boundary += r.boundary_loops[l].size();
  }
  MESSAGE("boundary vertices " << full_boundary << " -> " << kept_boundary);
  CHECK(kept_boundary < full_boundary);
  CHECK(kept_boundary >= full_boundary / 3);
}

TEST_CASE("decimate: bad input is an error") {
  Vertices V(4, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0;
  Faces F(2, 3);
  F << 0, 1, 2, 1, 3, 2;
  CHECK_THROWS_WITH_AS(decimate(V, F, 2), doctest::Contains("target_vertices = 2"), mg::Error);
  Faces G = F;
  G(1, 1) = 4;
  CHECK_THROWS_WITH_AS(decimate(V, G, 3), doctest::Contains("face 1 vertex 1 = 4"), mg::Error);
  Decimation d;
  d.kept = {0, 7};
  CHECK_THROWS_WITH_AS(apply_decimation(V, d), doctest::Contains("kept[1] = 7"), mg::Error);
}

// `meshgrad synth --vertices 300` used to give 452 vertices: with every boundary vertex locked the
// ICT face cannot get below that. decimate_to_target coarsens the boundary loops as far as needed.
TEST_CASE("decimate: decimate_to_target reaches 300 vertices on the ICT face, where locked boundaries stop near 450") {
  const Mesh full = read_mesh(mg::test::kNeutral);
  const Decimation locked = decimate(full.V, full.F, 300);
  MESSAGE("all boundary vertices locked: " << locked.kept.size() << " vertices for a target of 300");
  CHECK(locked.kept.size() > 315);  // why decimate_to_target exists
  const Decimation d = decimate_to_target(full.V, full.F, 300, 0.05);
  MESSAGE("decimate_to_target: " << d.kept.size() << " vertices");
  CHECK(d.kept.size() >= 300);
  CHECK(d.kept.size() <= 315);
  const Vertices V = apply_decimation(full.V, d);
  const auto defect = find_mesh_defect(V, d.F);
  CHECK_MESSAGE(!defect, (defect ? defect->message : ""));
  const TopologyReport r = topology_report(static_cast<int>(d.kept.size()), d.F);
  CHECK(r.manifold());
  CHECK(r.components == 1);
  const Decimation again = decimate_to_target(full.V, full.F, 300, 0.05);
  CHECK(again.kept == d.kept);
  CHECK_THROWS_WITH_AS(decimate_to_target(full.V, full.F, 300, -0.1), doctest::Contains("tolerance = -0.1"), mg::Error);
}
