// Deformation transfer on the ICT face: cases with an exact answer, determinism, bad input.
#include <string>

#include <Eigen/Geometry>
#include <doctest/doctest.h>

#include "autograd/base/error.hpp"
#include "ict_dir.hpp"
#include "autograd/base/npy.hpp"
#include "mesh/deformation_transfer.hpp"
#include "mesh/io.hpp"
#include "mesh/metrics.hpp"

using namespace mg::mesh;

namespace {

// neutral + a (K or E, V, 3) offset array's row k scaled by w.
Vertices plus_offset(const Vertices& V, const mg::NpyArray<float>& offsets, int k, double w) {
  Vertices out = V;
  const float* p = offsets.data.data() + size_t(k) * V.size();
  for (long i = 0; i < V.size(); ++i) out.data()[i] += w * p[i];
  return out;
}

double diameter(const Vertices& V) { return (V.colwise().maxCoeff() - V.colwise().minCoeff()).norm(); }

Vertices centred(const Vertices& V) { return V.rowwise() - V.colwise().mean(); }

struct IctModel {
  Mesh neutral = read_mesh(mg::test::kIct + "/neutral.obj");
  mg::NpyArray<float> identity = mg::read_npy<float>(mg::test::kIct + "/identity.npy");
  mg::NpyArray<float> expression = mg::read_npy<float>(mg::test::kIct + "/expression.npy");
  Vertices person() const {  // a fixed non-generic identity
    return plus_offset(plus_offset(plus_offset(neutral.V, identity, 0, 1.5), identity, 3, -1.0), identity, 7, 0.8);
  }
};

}  // namespace

TEST_CASE("deformation_transfer: neutral->neutral returns the target and a rigid rotation rotates it") {
  const IctModel ict;
  const Vertices target = ict.person();
  const DeformationTransfer dt(target, ict.neutral.F);
  const double d = diameter(target);

  const Vertices same = dt.transfer(ict.neutral.V, ict.neutral.V);
  const double rel = (same - target).rowwise().norm().maxCoeff() / d;
  MESSAGE("neutral->neutral max error / diameter = " << rel);
  CHECK(rel < 1e-9);

  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.2, 1.0, -0.4).normalized()).toRotationMatrix();
  Vertices rotated = ict.neutral.V * R.transpose();
  rotated.rowwise() += Eigen::RowVector3d(1.0, -2.0, 3.0);
  const Vertices out = dt.transfer(ict.neutral.V, rotated);
  const double rel_rot = (centred(out) - centred(target) * R.transpose()).rowwise().norm().maxCoeff() / d;
  MESSAGE("rigid rotation max error / diameter = " << rel_rot);
  CHECK(rel_rot < 1e-9);
  // The centroid moves with the source's centroid (SourceGradients::centroid_shift).
  CHECK((out.colwise().mean() - target.colwise().mean() - (rotated.colwise().mean() - ict.neutral.V.colwise().mean()))
            .norm() < 1e-9 * d);
}

TEST_CASE("deformation_transfer: source = target reproduces the source expression and reuse is deterministic") {
  const IctModel ict;
  const Faces& F = ict.neutral.F;
  const DeformationTransfer dt(ict.neutral.V, F);
  const double d = diameter(ict.neutral.V);
  for (int e : {0, 20}) {
    const Vertices expr = plus_offset(ict.neutral.V, ict.expression, e, 1.0);
    const double rel = (dt.transfer(ict.neutral.V, expr) - expr).rowwise().norm().maxCoeff() / d;
    MESSAGE("expression " << e << " reproduced, max error / diameter = " << rel);
    CHECK(rel < 1e-9);
  }

  // One factorisation, many sources: precomputed gradients give the same bits as the pair overload,
  // whatever was solved before.
  const Vertices person = ict.person();
  const DeformationTransfer dp(person, F);
  const Vertices e1 = plus_offset(ict.neutral.V, ict.expression, 26, 1.0),
                 e2 = plus_offset(ict.neutral.V, ict.expression, 45, 1.0);
  const Vertices a = dp.transfer(ict.neutral.V, e1);
  dp.transfer(ict.neutral.V, e2);
  const Vertices b = dp.transfer(source_gradients(ict.neutral.V, e1, F));
  CHECK(a == b);  // bit-identical

  // A real transfer moves the target like the source, close to ICT's linear approximation
  // (person + the same offsets), but not identical to it (the offsets are applied in the person's frames).
  const Vertices linear = plus_offset(person, ict.expression, 26, 1.0);
  const double moved = average_vertex_distance(person, linear);
  const double err = average_vertex_distance(a, linear);
  MESSAGE("jawOpen (26) on a person: E_avd to the linear blend " << err << " cm, expression size " << moved << " cm");
  CHECK(err > 0.0);
  CHECK(err < 0.25 * moved);
}

TEST_CASE("deformation_transfer: bad input names the element") {
  Vertices V(4, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0.2;
  Faces F(2, 3);
  F << 0, 1, 2, 1, 3, 2;
  const DeformationTransfer dt(V, F);
  CHECK_THROWS_WITH_AS(dt.transfer(V.topRows(3), V.topRows(3)), doctest::Contains("source has 3 vertices"), mg::Error);
  Vertices flat = V;
  flat.row(3) = 0.5 * (V.row(1) + V.row(2));  // triangle 1 collapses onto the diagonal
  CHECK_THROWS_WITH_AS(DeformationTransfer(flat, F), doctest::Contains("triangle 1 has zero area"), mg::Error);
  CHECK_THROWS_WITH_AS(dt.transfer(flat, V), doctest::Contains("source neutral triangle 1"), mg::Error);
  CHECK(dt.transfer(V, flat).allFinite());  // a source expression may collapse a triangle
  Faces G = F;
  G(0, 2) = 4;
  CHECK_THROWS_WITH_AS(DeformationTransfer(V, G), doctest::Contains("face 0 vertex 2 = 4"), mg::Error);
  Vertices V5(5, 3);
  V5 << V, Eigen::RowVector3d(3, 3, 3);
  CHECK_THROWS_WITH_AS(DeformationTransfer(V5, F), doctest::Contains("vertex 4 is in no face"), mg::Error);
}

TEST_CASE("deformation_transfer: separate components each keep their own centroid") {
  // Two disjoint quads; only the second one is rotated in the source.
  Vertices V(8, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0.2, 5, 0, 0, 6, 0, 0, 5, 1, 0.1, 6, 1, 0;
  Faces F(4, 3);
  F << 0, 1, 2, 1, 3, 2, 4, 5, 6, 5, 7, 6;
  Vertices T = 1.3 * V;
  T(3, 2) += 0.1;
  const DeformationTransfer dt(T, F);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  Vertices S = V;
  S.bottomRows(4) = V.bottomRows(4) * R.transpose();
  const Vertices out = dt.transfer(V, S);
  CHECK((out.topRows(4) - T.topRows(4)).cwiseAbs().maxCoeff() < 1e-12);
  const Vertices second = T.bottomRows(4), got = out.bottomRows(4);
  CHECK((centred(got) - centred(second) * R.transpose()).cwiseAbs().maxCoeff() < 1e-12);
}
