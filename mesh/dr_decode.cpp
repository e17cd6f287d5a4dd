#include "mesh/dr_decode.hpp"

#include <omp.h>

#include <cmath>
#include <string>
#include <vector>

#include "autograd/base/error.hpp"
#include "mesh/cotangent_weights.hpp"

namespace mg::mesh {

DrDecoder::DrDecoder(const DrReference& ref) : ref_(ref) {
  const int n = ref.n_vertices();
  if (n < 2) throw Error("DrDecoder: the reference needs at least 2 vertices");
  centroid_ = ref.V.colwise().mean();
  diameter_ = (ref.V.colwise().maxCoeff() - ref.V.colwise().minCoeff()).norm();
  const std::vector<int64_t>& ring_ptr = ref_.ring_ptr;
  const std::vector<int>& ring = ref_.ring;
  const std::vector<double>& weight = ref_.weight;
  weighted_edge_.resize(Eigen::Index(ring.size()), 3);
  ring_edge_sum_ = Vertices::Zero(n, 3);
  for (int i = 0; i < n; ++i)
    for (int64_t k = ring_ptr[size_t(i)]; k < ring_ptr[size_t(i) + 1]; ++k) {
      weighted_edge_.row(k) = weight[size_t(k)] * (ref.V.row(i) - ref.V.row(ring[size_t(k)]));  // c_ij e_ij
      ring_edge_sum_.row(i) += weighted_edge_.row(k);
    }
  // The positive weights must connect the mesh, or L has a null space beyond the constants.
  std::vector<char> seen(size_t(n), 0);
  std::vector<int> stack = {0};
  seen[0] = 1;
  while (!stack.empty()) {
    int i = stack.back();
    stack.pop_back();
    for (int64_t k = ring_ptr[size_t(i)]; k < ring_ptr[size_t(i) + 1]; ++k) {
      int j = ring[size_t(k)];
      if (weight[size_t(k)] > 0 && !seen[size_t(j)]) seen[size_t(j)] = 1, stack.push_back(j);
    }
  }
  for (int i = 0; i < n; ++i)
    if (!seen[size_t(i)])
      throw Error(msg("DrDecoder: vertex ", i,
                      " is not connected to vertex 0 by positive cotangent weights "
                      "(several components?): the reconstruction is not unique"));
  // L p' = b is singular only by translation. Fixing p'_0 = 0 (dropping row and column 0) gives the
  // same minimiser up to that translation, because the dropped equation is implied (sum_i b_i = 0);
  // the solution is then shifted to the reference centroid. Exact, and L stays sparse and SPD.
  // L is built from the same V and F as ref_.weight, so its entries are those weights.
  const Eigen::SparseMatrix<double> L = cotangent_laplacian(ref.V, ref.F).bottomRightCorner(n - 1, n - 1);
  ldlt_.compute(L);
  if (ldlt_.info() != Eigen::Success)
    throw Error(msg("DrDecoder: Cholesky factorisation of the reference cotangent Laplacian failed (",
                    ldlt_.info() == Eigen::NumericalIssue ? "numerical issue" : "invalid input", ")"));
  d_ = ldlt_.vectorD();
  if ((d_.array() <= 0).any())
    throw Error("DrDecoder: the reference cotangent Laplacian is not positive definite after fixing vertex 0");
  // solve() relies on Eigen's layout of the factor: compressed, strictly lower part only.
  const Eigen::SparseMatrix<double>& Lf = ldlt_.matrixL().nestedExpression();
  bool strict = Lf.isCompressed();
  for (int j = 0; strict && j < n - 1; ++j)
    for (int k = Lf.outerIndexPtr()[j]; k < Lf.outerIndexPtr()[j + 1]; ++k)
      strict = strict && Lf.innerIndexPtr()[k] > j;
  if (!strict) throw Error("DrDecoder: unexpected layout of Eigen's LDLT factor (not compressed strictly lower)");
}

DrDecoder::Rhs DrDecoder::right_hand_side(const std::vector<Eigen::Matrix3d>& T) const {
  const int n = n_vertices();
  Rhs b(n - 1, 3);
  // sum_j c_ij 1/2 (T_i + T_j) e_ij = 1/2 (T_i sum_j c_ij e_ij + sum_j T_j c_ij e_ij).
#pragma omp parallel for schedule(static)
  for (int i = 1; i < n; ++i) {
    Eigen::Vector3d s = T[size_t(i)] * ring_edge_sum_.row(i).transpose();
    for (int64_t k = ref_.ring_ptr[size_t(i)]; k < ref_.ring_ptr[size_t(i) + 1]; ++k)
      s.noalias() += T[size_t(ref_.ring[size_t(k)])] * weighted_edge_.row(k).transpose();
    b.row(i - 1) = 0.5 * s.transpose();
  }
  return b;
}

namespace {

// The LDL^T back-solve for W of the coordinate columns, stored interleaved in x (#V-1 by W,
// row-major, already permuted). Eigen's sparse triangular solve sweeps the factor once per
// column; here one sweep serves all W, which is what the solve costs (the factor is ~MBs, x fits
// in L2). L is unit lower with only the strictly lower part stored (checked in the constructor).
template <int W>
void ldlt_sweeps(const Eigen::SparseMatrix<double>& L, const Eigen::VectorXd& d, double* x) {
  const int n = int(L.cols());
  const int* outer = L.outerIndexPtr();
  const int* inner = L.innerIndexPtr();
  const double* val = L.valuePtr();
  for (int j = 0; j < n; ++j) {  // L y = P b
    const double* xj = x + int64_t(W) * j;
    for (int k = outer[j]; k < outer[j + 1]; ++k)
      for (int w = 0; w < W; ++w) x[int64_t(W) * inner[k] + w] -= val[k] * xj[w];
  }
  for (int j = 0; j < n; ++j)
    for (int w = 0; w < W; ++w) x[int64_t(W) * j + w] /= d[j];
  for (int j = n - 1; j >= 0; --j) {  // L^T z = D^-1 y
    // Two partial sums (even / odd entries) halve the dependency chain of this dot product.
    double s0[W], s1[W];
    for (int w = 0; w < W; ++w) s0[w] = x[int64_t(W) * j + w], s1[w] = 0;
    int k = outer[j];
    for (; k + 1 < outer[j + 1]; k += 2)
      for (int w = 0; w < W; ++w) {
        s0[w] -= val[k] * x[int64_t(W) * inner[k] + w];
        s1[w] -= val[k + 1] * x[int64_t(W) * inner[k + 1] + w];
      }
    if (k < outer[j + 1])
      for (int w = 0; w < W; ++w) s0[w] -= val[k] * x[int64_t(W) * inner[k] + w];
    for (int w = 0; w < W; ++w) x[int64_t(W) * j + w] = s0[w] + s1[w];
  }
}

}  // namespace

Vertices DrDecoder::solve(const Rhs& b) const {
  const int n = n_vertices(), m = n - 1;
  const auto& perm = ldlt_.permutationP().indices();
  const Eigen::SparseMatrix<double>& L = ldlt_.matrixL().nestedExpression();
  Vertices P(n, 3);
  P.row(0).setZero();
  // With 2 threads: two parts (x, y together; z alone) in separate buffers, one per thread; alone
  // (or inside an outer parallel region): one sweep for all three. Each column's arithmetic is the
  // same in every split, so the result does not depend on the thread count.
  const int parts = (omp_in_parallel() || omp_get_max_threads() < 2) ? 1 : 2;
#pragma omp parallel for schedule(static) num_threads(parts)
  for (int part = 0; part < parts; ++part) {
    const int c0 = 2 * part, W = parts == 1 ? 3 : 2 - part;
    std::vector<double> x(size_t(m) * size_t(W));
    for (int i = 0; i < m; ++i)
      for (int w = 0; w < W; ++w) x[size_t(W) * size_t(perm[i]) + size_t(w)] = b(i, c0 + w);
    if (W == 3) ldlt_sweeps<3>(L, d_, x.data());
    else if (W == 2) ldlt_sweeps<2>(L, d_, x.data());
    else ldlt_sweeps<1>(L, d_, x.data());
    for (int i = 0; i < m; ++i)
      for (int w = 0; w < W; ++w) P(i + 1, c0 + w) = x[size_t(W) * size_t(perm[i]) + size_t(w)];
  }
  return P;
}

Vertices DrDecoder::decode(const Features& features, const DecodeOptions& opt, DecodeReport* report) const {
  const int n = n_vertices();
  if (features.rows() != n || features.cols() != kDrDims)
    throw Error(msg("DrDecoder::decode: features are ", features.rows(), " x ", features.cols(), ", expected ", n,
                    " x ", kDrDims));
  if (!features.allFinite()) throw Error("DrDecoder::decode: features contain NaN or Inf");
  if (opt.iterations < 0) throw Error(msg("DrDecoder::decode: iterations is ", opt.iterations, ", expected >= 0"));
  if (!(opt.tolerance >= 0) || !std::isfinite(opt.tolerance))
    throw Error(msg("DrDecoder::decode: tolerance is ", opt.tolerance, ", expected a finite value >= 0"));
  std::vector<Eigen::Matrix3d> T{size_t(n)};
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) T[size_t(i)] = dr_transform(features.row(i).data());  // T*_i = exp(theta w) S_i
  const Rhs b_star = right_hand_side(T);
  Vertices P = solve(b_star);  // p_0 = D(T*), the plain least-squares solve (docs/dr.md)
  P.rowwise() += centroid_ - P.colwise().mean();
  DecodeReport rep;
  for (int k = 0; k < opt.iterations; ++k) {
    // D is linear in T: D(T* - E_T(p)) = solve(b* - b(E_T(p))). The update is centred (E_T ignores translation).
    Vertices dP = solve(b_star - right_hand_side(deformation_gradients(ref_, P)));
    dP.rowwise() -= dP.colwise().mean();
    P += dP;
    rep.iterations = k + 1;
    rep.last_update = dP.rowwise().norm().mean() / diameter_;
    if (rep.last_update < opt.tolerance) break;
  }
  if (report) *report = rep;
  return P;
}

std::vector<Vertices> DrDecoder::decode_batch(const std::vector<Features>& features, const DecodeOptions& opt) const {
  const int64_t n = int64_t(features.size());
  std::vector<Vertices> out(features.size());
  std::vector<std::string> errors(features.size());
#pragma omp parallel for schedule(dynamic)
  for (int64_t i = 0; i < n; ++i) {
    try {
      out[size_t(i)] = decode(features[size_t(i)], opt);  // nested pragmas inside run on this thread
    } catch (const std::exception& e) { errors[size_t(i)] = e.what(); }
  }
  for (int64_t i = 0; i < n; ++i)
    if (!errors[size_t(i)].empty()) throw Error(msg("DrDecoder::decode_batch: mesh ", i, ": ", errors[size_t(i)]));
  return out;
}

}  // namespace mg::mesh
