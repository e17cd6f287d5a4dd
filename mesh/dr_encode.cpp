#include "mesh/dr_encode.hpp"

#include <Eigen/Dense>
#include <Eigen/SVD>
#include <cmath>
#include <deque>

#include "autograd/base/error.hpp"
#include "mesh/cotangent_weights.hpp"
#include "mesh/validate.hpp"

namespace mg::mesh {

namespace {

using Mat3 = Eigen::Matrix3d;
using Vec3 = Eigen::Vector3d;

Vec3 row3(const Vertices& V, int i) { return V.row(i).transpose(); }

}  // namespace

Vertices scaled_vertex_normals(const DrReference& ref, const Vertices& V) {
  const int n = ref.n_vertices(), nf = int(ref.F.rows());
  // Area weighting: |(b - a) x (c - a)| is twice the face area. One cross product per face, then
  // summed per vertex in its face order (deterministic).
  Vertices C(nf, 3);
#pragma omp parallel for schedule(static)
  for (int f = 0; f < nf; ++f) {
    Vec3 a = row3(V, ref.F(f, 0));
    C.row(f) = (row3(V, ref.F(f, 1)) - a).cross(row3(V, ref.F(f, 2)) - a).transpose();
  }
  Vertices N(n, 3);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    Vec3 s = Vec3::Zero();
    for (int64_t k = ref.vf_ptr[size_t(i)]; k < ref.vf_ptr[size_t(i) + 1]; ++k) s += row3(C, ref.vf[size_t(k)]);
    double len = 0;
    const int64_t r0 = ref.ring_ptr[size_t(i)], r1 = ref.ring_ptr[size_t(i) + 1];
    for (int64_t k = r0; k < r1; ++k) len += (V.row(i) - V.row(ref.ring[size_t(k)])).norm();
    len /= double(std::max<int64_t>(r1 - r0, 1));
    double sn = s.norm();
    N.row(i) = sn > 0 ? Eigen::RowVector3d((s * (len / sn)).transpose()) : Eigen::RowVector3d::Zero();
  }
  return N;
}

DrReference make_dr_reference(const Vertices& V, const Faces& F, const DrOptions& opt) {
  validate_mesh(V, F, "DR reference");
  DrReference ref;
  ref.V = V;
  ref.F = F;
  ref.opt = opt;
  const int n = int(V.rows());
  // 1-rings and c_ij from the (symmetric, column-major) weight matrix; zero (clamped) weights stay in the ring.
  Eigen::SparseMatrix<double> W = cotangent_weights(V, F);
  W.makeCompressed();
  ref.ring_ptr.assign(size_t(n) + 1, 0);
  for (int i = 0; i < n; ++i) {
    double sum = 0;
    for (Eigen::SparseMatrix<double>::InnerIterator it(W, i); it; ++it) {
      ref.ring.push_back(int(it.row()));
      ref.weight.push_back(it.value());
      sum += it.value();
    }
    ref.ring_ptr[size_t(i) + 1] = int64_t(ref.ring.size());
    if (ref.ring_ptr[size_t(i) + 1] == ref.ring_ptr[size_t(i)])
      throw Error(msg("DR reference: vertex ", i, " is in no face (isolated vertices have no deformation gradient)"));
    if (!(sum > 0)) throw Error(msg("DR reference: vertex ", i, " has all cotangent weights zero (degenerate 1-ring)"));
  }
  ref.vf_ptr.assign(size_t(n) + 1, 0);
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) ++ref.vf_ptr[size_t(F(f, k)) + 1];
  for (int i = 0; i < n; ++i) ref.vf_ptr[size_t(i) + 1] += ref.vf_ptr[size_t(i)];
  ref.vf.resize(size_t(ref.vf_ptr.back()));
  {
    std::vector<int64_t> fill(ref.vf_ptr.begin(), ref.vf_ptr.end() - 1);
    for (int f = 0; f < int(F.rows()); ++f)
      for (int k = 0; k < 3; ++k) ref.vf[size_t(fill[size_t(F(f, k))]++)] = f;
  }
  ref.cbar.assign(size_t(n), 0.0);
  ref.normal = Vertices::Zero(n, 3);
  if (opt.normal_term) {
    ref.normal = scaled_vertex_normals(ref, V);
    for (int i = 0; i < n; ++i) {
      double s = 0;
      for (int64_t k = ref.ring_ptr[size_t(i)]; k < ref.ring_ptr[size_t(i) + 1]; ++k) s += ref.weight[size_t(k)];
      ref.cbar[size_t(i)] = s / double(ref.ring_ptr[size_t(i) + 1] - ref.ring_ptr[size_t(i)]);  // c̄_i
    }
  }
  ref.A_inv.resize(size_t(n));
  for (int i = 0; i < n; ++i) {
    Mat3 A = Mat3::Zero();
    for (int64_t k = ref.ring_ptr[size_t(i)]; k < ref.ring_ptr[size_t(i) + 1]; ++k) {
      Vec3 e = row3(V, i) - row3(V, ref.ring[size_t(k)]);  // e_ij = p_i - p_j
      A += ref.weight[size_t(k)] * e * e.transpose();
    }
    Vec3 nv = row3(ref.normal, i);
    A += ref.cbar[size_t(i)] * nv * nv.transpose();
    if (opt.normal_term) {
      Mat3 inv;
      bool ok = false;
      A.computeInverseWithCheck(inv, ok, 1e-300);
      if (!ok) throw Error(msg("DR reference: vertex ", i, ": singular 1-ring system even with the normal term"));
      ref.A_inv[size_t(i)] = inv;
    } else {
      // A flat 1-ring makes A rank 2: the minimum-norm T (pseudo-inverse) is what the paper's energy allows.
      ref.A_inv[size_t(i)] = A.completeOrthogonalDecomposition().pseudoInverse();
    }
  }
  return ref;
}

void polar_decomposition(const Mat3& T, Mat3& R, Mat3& S) {
  Eigen::JacobiSVD<Mat3, Eigen::NoQRPreconditioner> svd(T, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 U = svd.matrixU();
  const Mat3& Vm = svd.matrixV();
  Vec3 sigma = svd.singularValues();
  if ((U * Vm.transpose()).determinant() < 0) {  // proper rotation: flip the smallest singular direction
    U.col(2) = -U.col(2);
    sigma(2) = -sigma(2);
  }
  R = U * Vm.transpose();
  // S = V diag(sigma) V^T, built entrywise so that it is exactly symmetric.
  for (int a = 0; a < 3; ++a)
    for (int b = a; b < 3; ++b) {
      double s = 0;
      for (int k = 0; k < 3; ++k) s += sigma(k) * Vm(a, k) * Vm(b, k);
      S(a, b) = S(b, a) = s;
    }
}

Vec3 rotation_log(const Mat3& R) {
  Vec3 v(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));  // 2 sin(theta) w
  double s = 0.5 * v.norm(), c = std::clamp(0.5 * (R.trace() - 1), -1.0, 1.0);
  double theta = std::atan2(s, c);  // accurate at both ends, unlike acos(c) near 0
  if (c > 0) return 0.5 * (s > 0 ? theta / s : 1.0) * v;
  // Near pi the skew part vanishes: take w from the symmetric part (R + R^T)/2 - c I = (1 - c) w w^T,
  // and its sign from the skew part (arbitrary when that is zero; the 1-ring rule then decides).
  Mat3 B = 0.5 * (R + R.transpose()) - c * Mat3::Identity();
  int k = 0;
  B.diagonal().maxCoeff(&k);
  Vec3 w = B.col(k) / std::sqrt(B(k, k) * (1 - c));
  w.normalize();
  if (w.dot(v) < 0) w = -w;
  return theta * w;
}

Mat3 rotation_exp(const Vec3& r) {
  double t2 = r.squaredNorm(), t = std::sqrt(t2);
  Mat3 K;
  K << 0, -r(2), r(1), r(2), 0, -r(0), -r(1), r(0), 0;
  // Rodrigues; series for the two coefficients below 1e-4 rad, where they lose digits.
  double a = t < 1e-4 ? 1 - t2 / 6 : std::sin(t) / t;
  double b = t < 1e-4 ? 0.5 - t2 / 24 : (1 - std::cos(t)) / t2;
  return Mat3::Identity() + a * K + b * K * K;
}

std::array<Mat3, 3> rotation_exp_derivatives(const Vec3& r) {
  double t2 = r.squaredNorm(), t = std::sqrt(t2);
  Mat3 K;
  K << 0, -r(2), r(1), r(2), 0, -r(0), -r(1), r(0), 0;
  // R = I + a K + b K^2 with a, b functions of theta: dR/dr_k = a E_k + b (E_k K + K E_k)
  // + (a'/theta) r_k K + (b'/theta) r_k K^2, E_k = [e_k]x. The closed forms of a'/theta and b'/theta
  // cancel to ~eps/theta^4 near 0, so below 0.05 rad their series (exact there to ~1e-15) stand in.
  double a = t < 1e-4 ? 1 - t2 / 6 : std::sin(t) / t;
  double b = t < 1e-4 ? 0.5 - t2 / 24 : (1 - std::cos(t)) / t2;
  double da = t < 0.05 ? -1.0 / 3 + t2 / 30 - t2 * t2 / 840 : (t * std::cos(t) - std::sin(t)) / (t2 * t);
  double db = t < 0.05 ? -1.0 / 12 + t2 / 180 - t2 * t2 / 6720 : (t * std::sin(t) - 2 * (1 - std::cos(t))) / (t2 * t2);
  const Mat3 K2 = K * K;
  std::array<Mat3, 3> out;
  for (int k = 0; k < 3; ++k) {
    Mat3 E = Mat3::Zero();
    const int i = (k + 1) % 3, j = (k + 2) % 3;
    E(j, i) = 1, E(i, j) = -1;  // [e_k]x
    out[size_t(k)] = a * E + b * (E * K + K * E) + da * r(k) * K + db * r(k) * K2;
  }
  return out;
}

Mat3 dr_transform(const double* f) {
  Mat3 S;
  S << 1 + f[0], f[1], f[2], f[1], 1 + f[3], f[4], f[2], f[4], 1 + f[5];
  return rotation_exp(Vec3(f[6], f[7], f[8])) * S;  // T_i = exp(theta w) S_i
}

namespace {

// The axis-sign rule of docs/dr.md: a rotation vector with theta within pi_window of pi keeps or flips its
// sign to be closest to the mean log of already-decided neighbours. Vertices are decided in BFS
// order from the unambiguous ones (lowest index first), so the result is deterministic.
void fix_axis_signs(const DrReference& ref, Features& out) {
  const int n = ref.n_vertices();
  const double lim = M_PI - ref.opt.pi_window;
  std::vector<char> state(size_t(n), 0);  // 0 decided, 1 ambiguous waiting, 2 queued
  bool any = false;
  for (int i = 0; i < n; ++i)
    if (out.row(i).tail<3>().norm() > lim) state[size_t(i)] = 1, any = true;
  if (!any) return;
  std::deque<int> queue;
  auto push_neighbours = [&](int i) {
    for (int64_t k = ref.ring_ptr[size_t(i)]; k < ref.ring_ptr[size_t(i) + 1]; ++k) {
      int j = ref.ring[size_t(k)];
      if (state[size_t(j)] == 1) state[size_t(j)] = 2, queue.push_back(j);
    }
  };
  for (int i = 0; i < n; ++i)
    if (state[size_t(i)] == 0) push_neighbours(i);
  for (int seed = 0;;) {
    while (!queue.empty()) {
      int i = queue.front();
      queue.pop_front();
      Eigen::RowVector3d mean = Eigen::RowVector3d::Zero();
      for (int64_t k = ref.ring_ptr[size_t(i)]; k < ref.ring_ptr[size_t(i) + 1]; ++k) {
        int j = ref.ring[size_t(k)];
        if (state[size_t(j)] == 0) mean += out.row(j).tail<3>();
      }
      if (out.row(i).tail<3>().dot(mean) < 0) out.row(i).tail<3>() *= -1;
      state[size_t(i)] = 0;
      push_neighbours(i);
    }
    while (seed < n && state[size_t(seed)] != 1) ++seed;
    if (seed == n) break;
    state[size_t(seed)] = 0;  // a region with no decided neighbour keeps its first vertex's sign
    push_neighbours(seed);
  }
}

}  // namespace

std::vector<Mat3> deformation_gradients(const DrReference& ref, const Vertices& Vd) {
  const int n = ref.n_vertices();
  if (Vd.rows() != n) throw Error(msg("deformation_gradients: mesh has ", Vd.rows(), " vertices, the reference ", n));
  Vertices Nd = ref.opt.normal_term ? scaled_vertex_normals(ref, Vd) : Vertices::Zero(n, 3);
  std::vector<Mat3> T(static_cast<size_t>(n));
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    // T_i = B_i A_i^-1 written as I + D_i A_i^-1 with D_i = B_i - A_i built from differences: exact
    // identity for the reference itself and no cancellation for small deformations.
    const Vec3 pi = row3(ref.V, i), qi = row3(Vd, i);
    Mat3 D = Mat3::Zero();
    for (int64_t k = ref.ring_ptr[size_t(i)]; k < ref.ring_ptr[size_t(i) + 1]; ++k) {
      int j = ref.ring[size_t(k)];
      Vec3 e = pi - row3(ref.V, j);
      Vec3 de = (qi - row3(Vd, j)) - e;  // e'_ij - e_ij
      D.noalias() += (ref.weight[size_t(k)] * de) * e.transpose();
    }
    const Vec3 n0 = row3(ref.normal, i);
    D.noalias() += (ref.cbar[size_t(i)] * (row3(Nd, i) - n0)) * n0.transpose();
    T[size_t(i)] = Mat3::Identity();
    if (!D.isZero(0)) T[size_t(i)].noalias() += D * ref.A_inv[size_t(i)];
  }
  return T;
}

Features dr_encode(const DrReference& ref, const Vertices& Vd) {
  const int n = ref.n_vertices();
  if (Vd.rows() != n) throw Error(msg("dr_encode: mesh has ", Vd.rows(), " vertices, the reference ", n));
  for (int i = 0; i < n; ++i)
    if (!Vd.row(i).allFinite()) throw Error(msg("dr_encode: vertex ", i, " has a non-finite coordinate"));
  const std::vector<Mat3> T = deformation_gradients(ref, Vd);
  Features out(n, kDrDims);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    if (T[size_t(i)] == Mat3::Identity()) {  // the reference's own 1-ring: exactly 0
      out.row(i).setZero();
      continue;
    }
    Mat3 R, S;
    polar_decomposition(T[size_t(i)], R, S);
    Vec3 r = rotation_log(R);  // theta_i * w_i
    out.row(i) << S(0, 0) - 1, S(0, 1), S(0, 2), S(1, 1) - 1, S(1, 2), S(2, 2) - 1, r(0), r(1), r(2);
  }
  fix_axis_signs(ref, out);
  return out;
}

}  // namespace mg::mesh
