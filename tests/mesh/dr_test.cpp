// DR encode/decode (mesh/dr_encode.hpp, mesh/dr_decode.hpp) on the embedded ICT face: known answers
// for the identity, rigid motions, uniform scalings, rotations near pi, and the round trip of every
// ICT expression and 10 random identities.
#include <doctest/doctest.h>
#include <omp.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "autograd/base/error.hpp"
#include "ict_dir.hpp"
#include "autograd/base/npy.hpp"
#include "mesh/dr_decode.hpp"
#include "mesh/dr_encode.hpp"
#include "mesh/io.hpp"

using namespace mg::mesh;

namespace {

struct IctReference {
  Mesh neutral;
  DrReference ref;
  DrDecoder decoder;
  double diameter;  // bounding-box diagonal, cm
  IctReference()
      : neutral(read_mesh(mg::test::kIct + "/neutral.obj")),
        ref(make_dr_reference(neutral.V, neutral.F)),
        decoder(ref),
        diameter((neutral.V.colwise().maxCoeff() - neutral.V.colwise().minCoeff()).norm()) {}
};

const IctReference& ict() {
  static IctReference d;
  return d;
}

// Mean vertex distance after removing the translation (centroids matched): E_avd up to translation.
double avd_up_to_translation(const Vertices& A, const Vertices& B) {
  Eigen::RowVector3d t = B.colwise().mean() - A.colwise().mean();
  return ((A.rowwise() + t) - B).rowwise().norm().mean();
}

Vertices offset_mesh(const mg::NpyArray<float>& a, int k, double w) {
  const auto& V0 = ict().neutral.V;
  Vertices V = V0;
  const float* d = a.data.data() + int64_t(k) * V0.rows() * 3;
  for (Eigen::Index i = 0; i < V.size(); ++i) V.data()[i] += w * double(d[i]);
  return V;
}

Vertices transformed(const Eigen::Matrix3d& M, const Eigen::RowVector3d& t) {
  return (ict().neutral.V * M.transpose()).rowwise() + t;
}

}  // namespace

TEST_CASE("dr: the reference itself encodes to exactly zero and decodes to itself") {
  const auto& d = ict();
  Features f = dr_encode(d.ref, d.neutral.V);
  CHECK(f.rows() == 9409);
  CHECK(f.cols() == 9);
  CHECK(f.cwiseAbs().maxCoeff() == 0.0);
  Vertices back = d.decoder.decode(f);
  double err = avd_up_to_translation(back, d.neutral.V) / d.diameter;
  MESSAGE("reference round trip E_avd / diameter = " << err);
  CHECK(err < 1e-12);
  CHECK((back.colwise().mean() - d.neutral.V.colwise().mean()).norm() < 1e-12 * d.diameter);
}

TEST_CASE("dr: a rigid motion gives S = I and the same rotation vector everywhere, round trip exact") {
  const auto& d = ict();
  Eigen::Vector3d axis = Eigen::Vector3d(0.3, -0.5, 0.8).normalized();
  const double angle = 1.1;
  Eigen::Matrix3d R = Eigen::AngleAxisd(angle, axis).toRotationMatrix();
  Vertices M = transformed(R, Eigen::RowVector3d(3.0, -1.0, 7.5));
  Features f = dr_encode(d.ref, M);
  double s_err = f.leftCols(6).cwiseAbs().maxCoeff();
  double r_err = (f.rightCols(3).rowwise() - (angle * axis).transpose()).rowwise().norm().maxCoeff();
  MESSAGE("rigid: max |S - I| = " << s_err << ", max |r - theta w| = " << r_err);
  CHECK(s_err < 1e-10);
  CHECK(r_err < 1e-10);
  double t_err = 0;
  for (const Eigen::Matrix3d& T : deformation_gradients(d.ref, M)) t_err = std::max(t_err, (T - R).norm());
  CHECK(t_err < 1e-10);  // E_T, before the polar decomposition
  for (int it : {0, 2}) {
    DecodeOptions o;
    o.iterations = it;
    double err = avd_up_to_translation(d.decoder.decode(f, o), M) / d.diameter;
    MESSAGE("rigid round trip, " << it << " refinement steps: E_avd / diameter = " << err);
    CHECK(err < 1e-8);
  }
}

TEST_CASE("dr: uniform scaling by s gives S = sI and zero rotation, round trip exact") {
  const auto& d = ict();
  for (double s : {0.7, 1.3}) {
    Vertices M = transformed(s * Eigen::Matrix3d::Identity(), Eigen::RowVector3d(-2, 0.5, 1));
    Features f = dr_encode(d.ref, M);
    for (int c : {0, 3, 5}) CHECK((f.col(c).array() - (s - 1)).abs().maxCoeff() < 1e-10);
    for (int c : {1, 2, 4, 6, 7, 8}) CHECK(f.col(c).cwiseAbs().maxCoeff() < 1e-10);
    for (int it : {0, 2}) {
      DecodeOptions o;
      o.iterations = it;
      double err = avd_up_to_translation(d.decoder.decode(f, o), M) / d.diameter;
      MESSAGE("scaling " << s << ", " << it << " refinement steps: E_avd / diameter = " << err);
      CHECK(err < 1e-8);
    }
  }
}

TEST_CASE("dr: rotations by angles near pi give one consistent axis at every vertex") {
  const auto& d = ict();
  Eigen::Vector3d axis = Eigen::Vector3d(-0.2, 0.9, 0.4).normalized();
  for (double angle : {M_PI, M_PI - 1e-9, M_PI - 1e-4}) {
    Vertices M = transformed(Eigen::AngleAxisd(angle, axis).toRotationMatrix(), Eigen::RowVector3d(1, 2, 3));
    Features f = dr_encode(d.ref, M);
    Eigen::RowVector3d r0 = f.row(0).tail<3>();
    double spread = (f.rightCols(3).rowwise() - r0).rowwise().norm().maxCoeff();
    MESSAGE("angle pi - " << M_PI - angle << ": max |r_i - r_0| = " << spread);
    CHECK(spread < 1e-6);
    CHECK(std::abs(std::abs(r0.normalized().dot(axis.transpose())) - 1) < 1e-9);
    CHECK(std::abs(r0.norm() - angle) < 1e-7);
    if (angle < M_PI - 1e-6) CHECK(r0.dot(axis.transpose()) > 0);  // outside the window the log is unique
    CHECK(f.leftCols(6).cwiseAbs().maxCoeff() < 1e-9);
    CHECK(avd_up_to_translation(d.decoder.decode(f), M) / d.diameter < 1e-8);
  }
}

TEST_CASE("dr: rotation log and exp are inverse, theta in [0, pi]") {
  std::mt19937 gen(7);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int k = 0; k < 200; ++k) {
    Eigen::Vector3d axis = Eigen::Vector3d(u(gen), u(gen), u(gen)).normalized();
    double theta = k < 10 ? 1e-9 * k : M_PI * (0.5 + 0.5 * u(gen));
    Eigen::Matrix3d R = Eigen::AngleAxisd(theta, axis).toRotationMatrix();
    Eigen::Vector3d r = rotation_log(R);
    CHECK(r.norm() <= M_PI);
    CHECK((rotation_exp(r) - R).norm() < 1e-12);
    if (theta > 1e-12 && theta < M_PI - 1e-6) CHECK((r - theta * axis).norm() < 1e-9);
  }
  CHECK(rotation_log(Eigen::Matrix3d::Identity()).norm() == 0.0);
}

// The ICT meshes of the issue-3 "Done when": 53 full-weight expressions and 10 identities with
// N(0,1) weights on all 100 modes (seeded), each with its DR.
struct IctSet {
  std::vector<Vertices> mesh;
  std::vector<Features> dr;
  int n_expr = 53;
};

const IctSet& ict_set() {
  static const IctSet s = [] {
    IctSet r;
    auto expr = mg::read_npy<float>(mg::test::kIct + "/expression.npy", {53, 9409, 3});
    auto ident = mg::read_npy<float>(mg::test::kIct + "/identity.npy", {100, 9409, 3});
    for (int e = 0; e < 53; ++e) r.mesh.push_back(offset_mesh(expr, e, 1.0));
    std::mt19937 gen(2019);
    std::normal_distribution<double> normal(0, 1);
    for (int s = 0; s < 10; ++s) {
      Vertices M = ict().neutral.V;
      for (int k = 0; k < 100; ++k) M += offset_mesh(ident, k, normal(gen)) - ict().neutral.V;
      r.mesh.push_back(M);
    }
    for (const Vertices& M : r.mesh) r.dr.push_back(dr_encode(ict().ref, M));
    return r;
  }();
  return s;
}

// docs/dr.md, "Round trip": every mesh within 1e-4 x diameter with the default (refined) decode. The
// plain solve (iterations = 0) misses it on the jaw-open expressions (26, 28, 42: 2.5e-4) and on
// the random identities (1.6-2.2e-4); each refinement step must lower every mesh's error.
TEST_CASE("dr: round trip of every ICT expression and 10 random identities") {
  const auto& d = ict();
  const auto& set = ict_set();
  double worst[3] = {0, 0, 0}, sum[3] = {0, 0, 0};
  int plain_over = 0;
  for (size_t m = 0; m < set.mesh.size(); ++m) {
    const std::string kind = int(m) < set.n_expr ? "expression " : "identity sample ";
    const int idx = int(m) < set.n_expr ? int(m) : int(m) - set.n_expr;
    DecodeOptions plain, one;
    plain.iterations = 0;
    one.iterations = 1;
    double err[3] = {avd_up_to_translation(d.decoder.decode(set.dr[m], plain), set.mesh[m]) / d.diameter,
                     avd_up_to_translation(d.decoder.decode(set.dr[m], one), set.mesh[m]) / d.diameter,
                     avd_up_to_translation(d.decoder.decode(set.dr[m]), set.mesh[m]) / d.diameter};
    for (int k = 0; k < 3; ++k) worst[k] = std::max(worst[k], err[k]), sum[k] += err[k];
    plain_over += err[0] >= 1e-4;
    CHECK_MESSAGE(err[2] < 1e-4, kind, idx, ": E_avd / diameter = ", err[2]);
    CHECK_MESSAGE(err[1] < err[0], kind, idx, ": one refinement step ", err[1], " vs plain ", err[0]);
    CHECK_MESSAGE(err[2] < err[1], kind, idx, ": default ", err[2], " vs one step ", err[1]);
  }
  CHECK(plain_over > 0);  // the test set does exercise what the plain solve cannot do
  const std::string name[3] = {"plain", "1 step", "default"};
  for (int k = 0; k < 3; ++k)
    MESSAGE("ICT round trip E_avd / diameter, " << name[k] << ": mean " << sum[k] / double(set.mesh.size()) << " max "
                                                << worst[k]);
}

TEST_CASE("dr: refined decode stops at the tolerance, keeps noisy fields stable, rejects bad options") {
  const auto& d = ict();
  const auto& set = ict_set();
  // An exact (rigid) field: the first step's update is ~1e-16, below the default tolerance.
  Vertices M =
      transformed(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY()).toRotationMatrix(), Eigen::RowVector3d(1, 0, 0));
  DecodeReport rep;
  Vertices back = d.decoder.decode(dr_encode(d.ref, M), {}, &rep);
  CHECK(rep.iterations == 1);
  CHECK(rep.last_update < 1e-12);
  CHECK(avd_up_to_translation(back, M) / d.diameter < 1e-8);
  // A field that is no mesh's DR (a network output): refinement still lowers the error and the updates shrink.
  Features noisy = set.dr[26];
  std::mt19937 gen(5);
  std::normal_distribution<double> noise(0, 1e-2);
  for (Eigen::Index i = 0; i < noisy.size(); ++i) noisy.data()[i] += noise(gen);
  DecodeOptions plain, many;
  plain.iterations = 0;
  many.iterations = 4;
  many.tolerance = 0;
  DecodeReport r1, r4;
  DecodeOptions one = many;
  one.iterations = 1;
  d.decoder.decode(noisy, one, &r1);
  double e0 = avd_up_to_translation(d.decoder.decode(noisy, plain), set.mesh[26]) / d.diameter;
  double e4 = avd_up_to_translation(d.decoder.decode(noisy, many, &r4), set.mesh[26]) / d.diameter;
  MESSAGE("noisy field: E_avd / diameter plain " << e0 << ", 4 steps " << e4 << "; update " << r1.last_update << " -> "
                                                 << r4.last_update);
  CHECK(r4.iterations == 4);
  CHECK(e4 < e0);
  CHECK(r4.last_update < 0.5 * r1.last_update);
  // Bit-identical on 1 and 2 threads (the back-solve splits the coordinates differently).
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  Vertices p1 = d.decoder.decode(noisy);
  omp_set_num_threads(2);
  Vertices p2 = d.decoder.decode(noisy);
  omp_set_num_threads(threads);
  CHECK((p1.array() == p2.array()).all());
  DecodeOptions bad;
  bad.iterations = -1;
  CHECK_THROWS_WITH_AS(d.decoder.decode(set.dr[0], bad), doctest::Contains("iterations is -1, expected >= 0"),
                       mg::Error);
  bad.iterations = 1;
  bad.tolerance = std::nan("");
  CHECK_THROWS_WITH_AS(d.decoder.decode(set.dr[0], bad), doctest::Contains("tolerance is nan"), mg::Error);
}

TEST_CASE("dr: decode_batch gives each mesh exactly its single decode and names a bad mesh") {
  const auto& d = ict();
  const auto& set = ict_set();
  std::vector<Features> feats{set.dr[26], set.dr[0], set.dr[42]};
  const int threads = omp_get_max_threads();
  omp_set_num_threads(2);
  std::vector<Vertices> batch = d.decoder.decode_batch(feats);
  omp_set_num_threads(threads);
  REQUIRE(batch.size() == 3);
  for (size_t i = 0; i < feats.size(); ++i) CHECK((batch[i].array() == d.decoder.decode(feats[i]).array()).all());
  feats[1](5, 2) = std::nan("");
  CHECK_THROWS_WITH_AS(d.decoder.decode_batch(feats),
                       doctest::Contains("mesh 1: DrDecoder::decode: features contain NaN"), mg::Error);
}

TEST_CASE("dr: encoding is deterministic and rejects a mesh of another size") {
  const auto& d = ict();
  auto expr = mg::read_npy<float>(mg::test::kIct + "/expression.npy", {53, 9409, 3});
  Vertices M = offset_mesh(expr, 20, 1.0);
  Features a = dr_encode(d.ref, M), b = dr_encode(d.ref, M);
  CHECK((a.array() == b.array()).all());
  Vertices small = M.topRows(100);
  CHECK_THROWS_WITH_AS(dr_encode(d.ref, small), doctest::Contains("mesh has 100 vertices, the reference 9409"),
                       mg::Error);
  Features bad = Features::Zero(9409, 8);
  CHECK_THROWS_WITH_AS(d.decoder.decode(bad), doctest::Contains("expected 9409 x 9"), mg::Error);
  Vertices nan = M;
  nan(5, 1) = std::nan("");
  CHECK_THROWS_WITH_AS(dr_encode(d.ref, nan), doctest::Contains("vertex 5 has a non-finite"), mg::Error);
}

TEST_CASE("dr: without the normal term a flat patch still encodes its rigid motions on interior vertices") {
  // A planar 4x4 grid: interior 1-rings are flat, so A_i is rank 2 without the normal term; the
  // pseudo-inverse then loses the out-of-plane part, which the normal term restores (docs/dr.md).
  Vertices V(16, 3);
  Faces F(18, 3);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) V.row(4 * y + x) << x, y, 0;
  for (int y = 0, t = 0; y < 3; ++y)
    for (int x = 0; x < 3; ++x) {
      int a = 4 * y + x;
      F.row(t++) << a, a + 1, a + 5;
      F.row(t++) << a, a + 5, a + 4;
    }
  Eigen::Matrix3d R = Eigen::AngleAxisd(0.8, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix();
  Vertices M = V * R.transpose();
  DrOptions off;
  off.normal_term = false;
  Features with = dr_encode(make_dr_reference(V, F), M), without = dr_encode(make_dr_reference(V, F, off), M);
  CHECK(with.leftCols(6).cwiseAbs().maxCoeff() < 1e-10);
  CHECK(without.leftCols(6).cwiseAbs().maxCoeff() > 0.1);
}
