// Kabsch / Umeyama: recover known motions, on all points and on a subset; the reflection guard.
#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <doctest/doctest.h>

#include "autograd/base/error.hpp"
#include "mesh/rigid_align.hpp"

using namespace mg::mesh;

namespace {

Vertices random_points(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Vertices X(n, 3);
  for (int i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) X(i, c) = u(rng);
  return X;
}

// Largest |coordinate difference|; a plain loop (GCC 12 reports a false maybe-uninitialized in
// Eigen's AVX-512 reduction of a #V by 3 row-major array).
double max_abs_diff(const Vertices& A, const Vertices& B) {
  double m = 0.0;
  for (long i = 0; i < A.size(); ++i) m = std::max(m, std::abs(A.data()[i] - B.data()[i]));
  return m;
}

Eigen::Matrix3d known_rotation() {
  return Eigen::AngleAxisd(2.1, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()).toRotationMatrix();
}

}  // namespace

TEST_CASE("rigid_align: recovers a known rotation and translation") {
  const Vertices X = random_points(50, 1);
  RigidTransform truth;
  truth.R = known_rotation();
  truth.t << 3.0, -2.0, 0.5;
  const Vertices Y = apply_rigid(truth, X);
  const RigidTransform T = rigid_align(X, Y);
  CHECK((T.R - truth.R).cwiseAbs().maxCoeff() < 1e-12);
  CHECK((T.t - truth.t).cwiseAbs().maxCoeff() < 1e-12);
  CHECK(T.s == 1.0);
  CHECK(max_abs_diff(align_to(X, Y), Y) < 1e-12);

  // With scale (Umeyama).
  truth.s = 2.5;
  const RigidTransform S = rigid_align(X, apply_rigid(truth, X), {}, true);
  CHECK(S.s == doctest::Approx(2.5).epsilon(1e-13));
  CHECK((S.R - truth.R).cwiseAbs().maxCoeff() < 1e-12);
  CHECK((S.t - truth.t).cwiseAbs().maxCoeff() < 1e-12);
}

TEST_CASE("rigid_align: a vertex subset ignores the other vertices") {
  const Vertices X = random_points(40, 2);
  RigidTransform truth;
  truth.R = known_rotation();
  truth.t << -1.0, 0.0, 4.0;
  Vertices Y = apply_rigid(truth, X);
  std::vector<int> subset;
  for (int i = 0; i < 40; i += 3) subset.push_back(i);
  for (int i = 0; i < 40; ++i)
    if (i % 3) Y.row(i) += Eigen::RowVector3d(5.0, 5.0 * (i % 2), -3.0);  // gross outliers off the subset
  const RigidTransform T = rigid_align(X, Y, subset);
  CHECK((T.R - truth.R).cwiseAbs().maxCoeff() < 1e-12);
  CHECK((T.t - truth.t).cwiseAbs().maxCoeff() < 1e-12);
  CHECK((rigid_align(X, Y).R - truth.R).cwiseAbs().maxCoeff() > 1e-3);  // all points: pulled off
}

TEST_CASE("rigid_align: the reflection guard returns a proper rotation") {
  const Vertices X = random_points(30, 3);
  Vertices mirrored = X;
  mirrored.col(0) *= -1.0;  // the best orthogonal map is the reflection diag(-1, 1, 1)
  const RigidTransform T = rigid_align(X, mirrored);
  CHECK(T.R.determinant() == doctest::Approx(1.0).epsilon(1e-12));
  CHECK((T.R * T.R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-12);
  CHECK(max_abs_diff(apply_rigid(T, X), mirrored) > 1e-2);  // a rotation cannot reproduce a mirror image

  // Planar points: H has rank 2 and the SVD's third axis sign is arbitrary; without the guard
  // about half of all rotations would come back as reflections.
  Vertices P = X;
  P.col(2).setZero();
  RigidTransform truth;
  truth.R = known_rotation();
  const RigidTransform Tp = rigid_align(P, apply_rigid(truth, P));
  CHECK((Tp.R - truth.R).cwiseAbs().maxCoeff() < 1e-12);
}

TEST_CASE("rigid_align: bad input is an error") {
  const Vertices X = random_points(5, 4);
  CHECK_THROWS_WITH_AS(rigid_align(X, X.topRows(4)), doctest::Contains("Y has 4"), mg::Error);
  CHECK_THROWS_WITH_AS(rigid_align(X, X, {0, 1, 7}), doctest::Contains("subset[2] = 7"), mg::Error);
  CHECK_THROWS_WITH_AS(rigid_align(X, X, {0, 1}), doctest::Contains("at least 3"), mg::Error);
  Vertices line(4, 3);
  line << 0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3;
  CHECK_THROWS_WITH_AS(rigid_align(line, line), doctest::Contains("collinear"), mg::Error);
}

TEST_CASE("rigid_align: random proper rotations and translations at face scale, all points and a front-face subset") {
  std::mt19937 rng(7);
  std::normal_distribution<double> g(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    Vertices X = 90.0 * random_points(200, 100 + unsigned(trial));  // a face-sized cloud, mm
    RigidTransform truth;
    truth.R = Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized().toRotationMatrix();
    truth.t << 50.0 * g(rng), 50.0 * g(rng), 50.0 * g(rng);
    REQUIRE(truth.R.determinant() == doctest::Approx(1.0));
    Vertices Y = apply_rigid(truth, X);
    std::vector<int> front;
    for (int i = 0; i < 200; ++i)
      if (X(i, 2) > 0) front.push_back(i);                          // the half in front
      else Y.row(i) += Eigen::RowVector3d(g(rng), g(rng), g(rng));  // the rest moves on its own
    const RigidTransform T = rigid_align(X, Y, front);
    CHECK((T.R - truth.R).cwiseAbs().maxCoeff() < 1e-9);
    CHECK((T.t - truth.t).cwiseAbs().maxCoeff() < 1e-9);
    const Vertices clean = apply_rigid(truth, X);
    const RigidTransform A = rigid_align(X, clean);
    CHECK((A.R - truth.R).cwiseAbs().maxCoeff() < 1e-9);
    CHECK((A.t - truth.t).cwiseAbs().maxCoeff() < 1e-9);
  }
}
