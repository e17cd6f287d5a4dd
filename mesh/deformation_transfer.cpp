#include "mesh/deformation_transfer.hpp"

#include <cmath>
#include <numeric>

#include <Eigen/Geometry>
#include <Eigen/LU>

#include "autograd/base/error.hpp"

namespace mg::mesh {
namespace {

void check_faces(const Faces& F, long nv, const char* who) {
  if (F.rows() == 0) throw Error(msg(who, ": no faces"));
  for (long f = 0; f < F.rows(); ++f)
    for (int c = 0; c < 3; ++c)
      if (F(f, c) < 0 || F(f, c) >= nv)
        throw Error(msg(who, ": face ", f, " vertex ", c, " = ", F(f, c), " is out of range [0, ", nv, ")"));
}

// S&P §3 frame [v2−v1, v3−v1, v4−v1] with v4 − v1 = n/√‖n‖, n = (v2−v1)×(v3−v1): the 4th
// vertex makes the affine map of a triangle a full 3x3 matrix, scaled so that it has length units.
// Always fills frame (4th column 0 for a collapsed triangle); returns false if the triangle has
// zero area, i.e. its area is round-off of its edge lengths.
bool triangle_frame(const Vertices& V, const Faces& F, long f, Eigen::Matrix3d& frame) {
  const Eigen::Vector3d a = V.row(F(f, 0)).transpose(), b = V.row(F(f, 1)).transpose(), c = V.row(F(f, 2)).transpose();
  const Eigen::Vector3d e1 = b - a, e2 = c - a, n = e1.cross(e2);
  const double nn = n.norm();
  frame.col(0) = e1;
  frame.col(1) = e2;
  frame.col(2) = nn > 0.0 ? Eigen::Vector3d(n / std::sqrt(nn)) : Eigen::Vector3d::Zero();
  return nn > 1e-14 * std::max(e1.squaredNorm(), e2.squaredNorm()) && std::isfinite(nn);
}

// Connected components of the face graph, numbered in order of their lowest vertex.
int face_components(const Faces& F, int nv, std::vector<int>& comp) {
  std::vector<int> parent(nv);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (long f = 0; f < F.rows(); ++f)
    for (int c = 1; c < 3; ++c) {
      int r0 = find(F(f, 0)), r1 = find(F(f, c));
      if (r0 != r1) parent[std::max(r0, r1)] = std::min(r0, r1);  // root = lowest vertex
    }
  comp.assign(nv, -1);
  std::vector<int> id_of_root(nv, -1);
  int n = 0;
  for (int v = 0; v < nv; ++v) {
    int r = find(v);
    if (id_of_root[r] < 0) id_of_root[r] = n++;
    comp[v] = id_of_root[r];
  }
  return n;
}

Vertices component_centroids(const Vertices& V, const std::vector<int>& comp, int ncomp) {
  Vertices c = Vertices::Zero(ncomp, 3);
  Eigen::VectorXd count = Eigen::VectorXd::Zero(ncomp);
  for (long v = 0; v < V.rows(); ++v) c.row(comp[v]) += V.row(v), count(comp[v]) += 1;
  for (int k = 0; k < ncomp; ++k) c.row(k) /= count(k);
  return c;
}

}  // namespace

SourceGradients source_gradients(const Vertices& source_neutral, const Vertices& source_deformed, const Faces& F) {
  const long nv = source_neutral.rows();
  if (source_deformed.rows() != nv)
    throw Error(msg("deformation transfer: source neutral has ", nv, " vertices, source deformed has ",
                    source_deformed.rows()));
  if (!source_neutral.allFinite() || !source_deformed.allFinite())
    throw Error("deformation transfer: non-finite source vertex position");
  check_faces(F, nv, "deformation transfer (source)");
  SourceGradients out;
  out.Q.resize(F.rows());
  long bad = -1;
#pragma omp parallel for schedule(static)
  for (long f = 0; f < F.rows(); ++f) {
    Eigen::Matrix3d V0, V1;
    if (!triangle_frame(source_neutral, F, f, V0)) {
#pragma omp critical
      if (bad < 0 || f < bad) bad = f;
      continue;
    }
    triangle_frame(source_deformed, F, f, V1);  // a collapsed deformed triangle is a valid target
    out.Q[f] = V1 * V0.inverse();               // Q_t = Ṽ_t V_t⁻¹ (S&P eq. 2)
  }
  if (bad >= 0) throw Error(msg("deformation transfer: source neutral triangle ", bad, " has zero area"));
  std::vector<int> comp;
  const int ncomp = face_components(F, static_cast<int>(nv), comp);
  out.centroid_shift =
      component_centroids(source_deformed, comp, ncomp) - component_centroids(source_neutral, comp, ncomp);
  return out;
}

DeformationTransfer::DeformationTransfer(const Vertices& target_neutral, const Faces& F)
    : nv_(static_cast<int>(target_neutral.rows())), nf_(static_cast<int>(F.rows())), F_(F) {
  if (nv_ == 0) throw Error("deformation transfer: empty target mesh");
  if (!target_neutral.allFinite()) throw Error("deformation transfer: non-finite target vertex position");
  check_faces(F, nv_, "deformation transfer (target)");
  std::vector<char> used(nv_, 0);
  for (long f = 0; f < F.rows(); ++f)
    for (int c = 0; c < 3; ++c) used[F(f, c)] = 1;
  for (int v = 0; v < nv_; ++v)
    if (!used[v]) throw Error(msg("deformation transfer: vertex ", v, " is in no face (its position is undetermined)"));

  const int ncomp = face_components(F, nv_, component_);
  target_centroid_ = component_centroids(target_neutral, component_, ncomp);
  pinned_.assign(ncomp, -1);
  for (int v = 0; v < nv_; ++v)
    if (pinned_[component_[v]] < 0) pinned_[component_[v]] = v;
  pinned_pos_ = target_neutral(pinned_, Eigen::all);

  // Unknowns: the #V vertices minus the pinned ones. S&P also solve for a 4th vertex per target
  // triangle, but it only enters its own triangle's rows and can be eliminated in closed form:
  // with W_t = [E_t, n̂_t] and n̂_t ⟂ E_t, W_t⁻¹ = [E_t⁺; n̂_tᵀ/‖n̂_t‖²], the optimal 4th vertex zeroes
  // the normal part, and what remains is Σ_t ‖E'_t E_t⁺ − Q_t P_t‖²_F with P_t the projector onto
  // the triangle's plane — the same minimiser in #V unknowns instead of #V + #F (Botsch et al. 2006).
  // Row 3t+k of A is row k of E_t⁺ᵀ E'_tᵀ = M(k,0)(x_b − x_a) + M(k,1)(x_c − x_a), M = E_t⁺ᵀ (3x2);
  // its right-hand side is row k of Q_tᵀ (the part outside the plane is orthogonal to A's range, so
  // Aᵀ removes it and P_t need not be formed).
  unknown_of_.assign(nv_, 0);
  std::vector<int> pin_col(nv_, -1);
  for (int k = 0; k < ncomp; ++k) pin_col[pinned_[k]] = k, unknown_of_[pinned_[k]] = -1;
  int nu = 0;
  for (int v = 0; v < nv_; ++v)
    if (unknown_of_[v] == 0) unknown_of_[v] = nu++;

  std::vector<Eigen::Triplet<double>> tr, tp;
  tr.reserve(9 * size_t(nf_));
  for (int f = 0; f < nf_; ++f) {
    Eigen::Matrix3d W;
    if (!triangle_frame(target_neutral, F, f, W))
      throw Error(msg("deformation transfer: target neutral triangle ", f, " has zero area"));
    const Eigen::Matrix<double, 3, 2> E = W.leftCols<2>();
    const Eigen::Matrix<double, 3, 2> M = E * (E.transpose() * E).inverse();  // E⁺ᵀ
    const int idx[3] = {F(f, 0), F(f, 1), F(f, 2)};
    for (int k = 0; k < 3; ++k) {
      const double coef[3] = {-(M(k, 0) + M(k, 1)), M(k, 0), M(k, 1)};
      for (int m = 0; m < 3; ++m) {
        const int u = idx[m];
        if (unknown_of_[u] >= 0) tr.emplace_back(3 * f + k, unknown_of_[u], coef[m]);
        else tp.emplace_back(3 * f + k, pin_col[u], coef[m]);
      }
    }
  }
  Eigen::SparseMatrix<double> A(3 * nf_, nu);
  A.setFromTriplets(tr.begin(), tr.end());
  Eigen::SparseMatrix<double, Eigen::RowMajor> Ap(3 * nf_, ncomp);
  Ap.setFromTriplets(tp.begin(), tp.end());
  At_ = A.transpose();
  pinned_rhs_ = At_ * (Ap * pinned_pos_);  // the pinned vertices' constant part of the right-hand side
  const Eigen::SparseMatrix<double> AtA = (At_ * A).pruned();
  ldlt_.compute(AtA);
  if (ldlt_.info() != Eigen::Success)
    throw Error(msg("deformation transfer: factorising the ", nu, "-unknown normal matrix failed (Eigen info ",
                    int(ldlt_.info()), ")"));
}

Vertices DeformationTransfer::transfer(const Vertices& source_neutral, const Vertices& source_deformed) const {
  if (source_neutral.rows() != nv_)
    throw Error(msg("deformation transfer: source has ", source_neutral.rows(), " vertices, target has ", nv_));
  return transfer(source_gradients(source_neutral, source_deformed, F_));
}

Vertices DeformationTransfer::transfer(const SourceGradients& source) const {
  const int ncomp = static_cast<int>(pinned_.size());
  if (static_cast<int>(source.Q.size()) != nf_ || source.centroid_shift.rows() != ncomp)
    throw Error(msg("deformation transfer: source gradients for ", source.Q.size(), " triangles / ",
                    source.centroid_shift.rows(), " components, target has ", nf_, " / ", ncomp));
  // b = Aᵀ C − Aᵀ A_p x_p, where row 3t+k of C is row k of Q_tᵀ (column k of Q_t). One row per
  // unknown, each a fixed-order sum, so the result does not depend on the thread count.
  const long nu = At_.rows();
  Eigen::MatrixXd b(nu, 3);
#pragma omp parallel for schedule(static)
  for (long r = 0; r < nu; ++r) {
    Eigen::RowVector3d s = -pinned_rhs_.row(r);
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(At_, r); it; ++it)
      s += it.value() * source.Q[it.col() / 3].col(it.col() % 3).transpose();
    b.row(r) = s;
  }
  const Eigen::MatrixXd x = ldlt_.solve(b);
  if (ldlt_.info() != Eigen::Success) throw Error("deformation transfer: back-solve failed");

  Vertices out(nv_, 3);
  for (int v = 0; v < nv_; ++v)
    out.row(v) = unknown_of_[v] >= 0 ? Eigen::RowVector3d(x.row(unknown_of_[v])) : pinned_pos_.row(component_[v]);
  // Per component: centroid = target centroid + the source's centroid displacement.
  const Vertices shift = target_centroid_ + source.centroid_shift - component_centroids(out, component_, ncomp);
  out += shift(component_, Eigen::all);
  if (!out.allFinite()) throw Error("deformation transfer: solution is not finite");
  return out;
}

}  // namespace mg::mesh
