// Training of the FLAME-style model (docs/baselines.md, "FLAME-style (trained here)"): the template
// and identity blendshapes from the neutrals, the jaw found in the data, then rounds that alternate,
// as FLAME's training does, a pose fit of every training mesh, the skinning weights (Adam on our
// autograd) and the expression blendshapes of the unposed residuals.
#include <algorithm>
#include <cmath>
#include <numeric>

#include "autograd/base/error.hpp"
#include "layers/adam.hpp"
#include "mesh/graph.hpp"
#include "models/baselines/flame_model.hpp"
#include "models/baselines/flame_ops.hpp"

namespace mg::baselines {

namespace {

using flame::kJoints;

// Mesh edges (u < v), ascending: the smoothness prior's graph.
std::vector<std::array<int, 2>> mesh_edges(int V, const mesh::Faces& F) {
  const Csr<double> A = mesh::adjacency(V, F);
  std::vector<std::array<int, 2>> edges;
  for (int64_t u = 0; u < A.rows; ++u)
    for (int64_t e = A.row_ptr[size_t(u)]; e < A.row_ptr[size_t(u) + 1]; ++e)
      if (A.col[size_t(e)] > u) edges.push_back({int(u), A.col[size_t(e)]});
  return edges;
}

Eigen::Vector3d vertex(const Eigen::VectorXd& x, Eigen::Index v) { return x.segment<3>(3 * v); }

// The jaw, found where the training expressions' mean displacement looks most like a rotation. For
// each expression j, its 10 % most displaced vertices: the infinitesimal rigid motion d = w x x + tau
// fitted to them (least squares) scores the expression by the displacement it explains. The best
// one gives the jaw: the axis a, the direction its displacements are most orthogonal to (the least
// eigenvector of sum d d^T); the pivot c, from the chords: a point turned about an axis through c
// stays as far from c, so d_v . (x_v + d_v / 2 - c) = 0 (linear in c, min-norm around the vertices'
// centroid; exact for the vertices that follow the jaw fully); the angle phi, the median over those
// vertices of 2 asin(|d_v| / (2 r_v)); and each vertex's initial jaw weight, the share of that
// rotation it follows, <d_v, q_v> / |q_v|^2 clamped to [0, 1], q_v = (R(a, phi) - I)(x_v - c).
struct JawGuess {
  Eigen::Vector3d pivot = Eigen::Vector3d::Zero();
  Eigen::VectorXd weight;  // V
};

JawGuess guess_jaw(const Eigen::MatrixXd& meshes, int n_id, int n_exp, const Eigen::VectorXd& T_bar) {
  const Eigen::Index V = T_bar.size() / 3, n = std::max<Eigen::Index>(std::min<Eigen::Index>(V, 10), V / 10);
  JawGuess best;
  best.weight = Eigen::VectorXd::Zero(V);
  double best_score = 0;
  Eigen::VectorXd best_d;
  std::vector<Eigen::Index> best_top;
  for (int j = 1; j < n_exp; ++j) {
    Eigen::VectorXd d = Eigen::VectorXd::Zero(3 * V);
    for (int i = 0; i < n_id; ++i) d += meshes.col(i * n_exp + j) - meshes.col(i * n_exp);
    d /= double(n_id);
    std::vector<Eigen::Index> order(static_cast<size_t>(V));
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) {
      return d.segment<3>(3 * a).squaredNorm() > d.segment<3>(3 * b).squaredNorm();
    });
    order.resize(size_t(n));
    Eigen::MatrixXd A(3 * n, 6);
    Eigen::VectorXd b(3 * n);
    for (Eigen::Index r = 0; r < n; ++r) {
      const Eigen::Vector3d x = vertex(T_bar, order[size_t(r)]);
      Eigen::Matrix3d cross;  // w x x = -[x]x w
      cross << 0, x.z(), -x.y(), -x.z(), 0, x.x(), x.y(), -x.x(), 0;
      A.block(3 * r, 0, 3, 3) = cross;
      A.block(3 * r, 3, 3, 3).setIdentity();
      b.segment<3>(3 * r) = d.segment<3>(3 * order[size_t(r)]);
    }
    const double score = b.squaredNorm() - (A * LeastSquares(A).solve(b) - b).squaredNorm();
    if (!(score > best_score)) continue;
    best_score = score;
    best_d = d;
    best_top = order;
  }
  if (best_top.empty()) return best;
  const Eigen::VectorXd& d = best_d;
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::MatrixXd C(n, 3);
  Eigen::VectorXd rhs(n);
  for (Eigen::Index r = 0; r < n; ++r) {
    const Eigen::Index v = best_top[size_t(r)];
    scatter += d.segment<3>(3 * v) * d.segment<3>(3 * v).transpose();
    centroid += vertex(T_bar, v) / double(n);
  }
  for (Eigen::Index r = 0; r < n; ++r) {
    const Eigen::Index v = best_top[size_t(r)];
    const Eigen::Vector3d dv = d.segment<3>(3 * v);
    C.row(r) = dv.transpose();
    rhs(r) = dv.dot(vertex(T_bar, v) + dv / 2 - centroid);
  }
  best.pivot = centroid + LeastSquares(C).solve(rhs);
  const SymmetricEigen es = descending_eigen(scatter, "train_flame: jaw axis");
  Eigen::Vector3d axis = es.vectors.col(2);
  std::vector<double> angles;
  double orientation = 0;
  for (Eigen::Index v : best_top) {
    const Eigen::Vector3d arm = vertex(T_bar, v) - best.pivot, dv = d.segment<3>(3 * v);
    orientation += axis.cross(arm).dot(dv);
    const double radius = (arm - axis * axis.dot(arm)).norm();
    if (radius > 0) angles.push_back(2 * std::asin(std::min(1.0, dv.norm() / (2 * radius))));
  }
  if (orientation < 0) axis = -axis;
  if (angles.empty()) return best;
  std::nth_element(angles.begin(), angles.begin() + long(angles.size() / 2), angles.end());
  const Eigen::Matrix3d turn = flame::rodrigues(angles[angles.size() / 2] * axis) - Eigen::Matrix3d::Identity();
  for (Eigen::Index v = 0; v < V; ++v) {
    const Eigen::Vector3d q = turn * (vertex(T_bar, v) - best.pivot);
    const double qq = q.squaredNorm();
    best.weight(v) = qq > 0 ? std::clamp(d.segment<3>(3 * v).dot(q) / qq, 0.0, 1.0) : 0.0;
  }
  return best;
}

// The joint regressor: row k the affine combination a of vertices nearest to a Gaussian prior p
// around joint k (its max(16, V / 20) nearest template vertices, sigma their median distance), in
// the metric sum (a_v - p_v)^2 / p_v, with sum a = 1 and sum a_v T_bar_v = J_k (Lagrange: 4 by 4).
Eigen::MatrixXd joint_regressor(const Eigen::VectorXd& T_bar, const flame::Joints& J) {
  const Eigen::Index V = T_bar.size() / 3, n = std::min<Eigen::Index>(V, std::max<Eigen::Index>(16, V / 20));
  Eigen::MatrixXd R = Eigen::MatrixXd::Zero(kJoints, V);
  for (int k = 0; k < kJoints; ++k) {
    const Eigen::Vector3d Jk = J.row(k).transpose();
    std::vector<Eigen::Index> order(static_cast<size_t>(V));
    std::iota(order.begin(), order.end(), 0);
    auto dist = [&](Eigen::Index v) { return (vertex(T_bar, v) - Jk).squaredNorm(); };
    std::stable_sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) { return dist(a) < dist(b); });
    const double sigma2 = std::max(dist(order[size_t(n / 2)]), 1e-12);
    Eigen::VectorXd p(n);
    Eigen::MatrixXd C(n, 4);
    for (Eigen::Index r = 0; r < n; ++r) {
      p(r) = std::exp(-dist(order[size_t(r)]) / (2 * sigma2));
      C.row(r) << vertex(T_bar, order[size_t(r)]).transpose(), 1.0;
    }
    p /= p.sum();
    const Eigen::Vector4d target(Jk.x(), Jk.y(), Jk.z(), 1.0);
    const Eigen::MatrixXd M = C.transpose() * p.asDiagonal() * C;
    const Eigen::VectorXd lambda = LeastSquares(M).solve(target - C.transpose() * p);
    const Eigen::VectorXd a = p + p.asDiagonal() * (C * lambda);
    for (Eigen::Index r = 0; r < n; ++r) R(k, order[size_t(r)]) = a(r);
  }
  return R;
}

flame::Joints regress(const Eigen::MatrixXd& R, const Eigen::VectorXd& x) {
  return R * Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(x.data(), x.size() / 3, 3);
}

// Rows (w0, w1, 1 - (w0 + w1)): the sum is then exactly 1 in floating point, so the rest pose
// reproduces the rest shape bit for bit (flame_kinematics.hpp, skin).
Eigen::MatrixXd simplex_rows(Eigen::MatrixXd W) {
  for (Eigen::Index v = 0; v < W.rows(); ++v) {
    W.row(v) /= W.row(v).sum();
    W(v, 2) = 1.0 - (W(v, 0) + W(v, 1));
  }
  return W;
}

// The initial weights: the jaw from the data (guess_jaw); below the chin (the lowest vertex that is
// more jaw than not) the root, the neck's base; the rest of the head follows the neck. Joints: the
// root at the centroid of its region, the neck at the centroid of the cross-section at the chin's
// height, the jaw at the pivot.
void initial_rig(const Eigen::VectorXd& T_bar, const JawGuess& jaw, Eigen::MatrixXd& W, flame::Joints& J) {
  const Eigen::Index V = T_bar.size() / 3;
  double ymin = 1e300, ymax = -1e300, ychin = 1e300;
  for (Eigen::Index v = 0; v < V; ++v) {
    const double y = T_bar(3 * v + 1);
    ymin = std::min(ymin, y);
    ymax = std::max(ymax, y);
    if (jaw.weight(v) > 0.5) ychin = std::min(ychin, y);
  }
  if (ychin > ymax) ychin = ymin;  // no jaw found: no root region either
  const double s = std::max(0.03 * (ymax - ymin), 1e-9);
  W.resize(V, kJoints);
  Eigen::Vector3d root = Eigen::Vector3d::Zero(), neck = Eigen::Vector3d::Zero(), all = Eigen::Vector3d::Zero();
  double root_mass = 0, neck_count = 0;
  for (Eigen::Index v = 0; v < V; ++v) {
    const double y = T_bar(3 * v + 1), b = jaw.weight(v), r = 1.0 / (1.0 + std::exp((y - ychin) / s));
    W.row(v) << r * (1 - b), (1 - r) * (1 - b), b;
    root += r * vertex(T_bar, v);
    root_mass += r;
    all += vertex(T_bar, v) / double(V);
    if (std::abs(y - ychin) < 2 * s) {
      neck += vertex(T_bar, v);
      ++neck_count;
    }
  }
  J.row(1) = (neck_count > 0 ? neck / neck_count : all).transpose();
  J.row(0) = root_mass > 1e-6 ? Eigen::RowVector3d((root / root_mass).transpose()) : Eigen::RowVector3d(J.row(1));
  J.row(2) = jaw.pivot.transpose();
}

}  // namespace

FlameModel train_flame(const Eigen::MatrixXd& meshes, int n_id, int n_exp, const mesh::Faces& faces,
                       const FlameOptions& opt) {
  if (n_id < 2 || n_exp < 2)
    throw Error(msg("train_flame: ", n_id, " identities x ", n_exp,
                    " expressions, expected >= 2 each (PCA of identities and of expression residuals)"));
  if (meshes.cols() != Eigen::Index(n_id) * n_exp)
    throw Error(msg("train_flame: meshes has ", meshes.cols(), " columns, expected N_id * N_exp = ", n_id, " * ", n_exp,
                    " = ", Eigen::Index(n_id) * n_exp));
  if (meshes.rows() == 0 || meshes.rows() % 3 != 0)
    throw Error(msg("train_flame: meshes has ", meshes.rows(), " rows, expected 3V (x y z per vertex)"));
  if (opt.rank_id < 1 || opt.rank_exp < 1)
    throw Error(msg("train_flame: ranks ", opt.rank_id, " x ", opt.rank_exp, ", expected >= 1 each"));
  if (opt.rounds < 1 || opt.weight_steps < 0 || !(opt.weight_lr > 0) || !(opt.smoothness >= 0) ||
      opt.fit_iterations < 1)
    throw Error(msg("train_flame: rounds ", opt.rounds, ", weight steps ", opt.weight_steps, ", lr ", opt.weight_lr,
                    ", smoothness ", opt.smoothness, ", fit iterations ", opt.fit_iterations,
                    "; expected >= 1, >= 0, > 0, >= 0, >= 1"));
  if (!meshes.allFinite()) throw Error("train_flame: meshes contain a non-finite coordinate");
  const Eigen::Index D = meshes.rows(), V = D / 3;
  if (faces.rows() == 0 || faces.minCoeff() < 0 || faces.maxCoeff() >= V)
    throw Error(msg("train_flame: faces must be a non-empty #F by 3 list of indices in [0, ", V, ")"));

  FlameModel m;
  m.n_vertices = int(V);
  m.rank_id = int(std::min<Eigen::Index>({opt.rank_id, n_id - 1, D}));
  m.rank_exp = int(std::min<Eigen::Index>({opt.rank_exp, Eigen::Index(n_id) * (n_exp - 1), D}));
  m.fit_iterations = opt.fit_iterations;
  const Eigen::MatrixXd neutrals = meshes(Eigen::all, Eigen::seqN(0, n_id, n_exp));
  m.T_bar = neutrals.rowwise().mean();
  m.S = principal_directions(neutrals.colwise() - m.T_bar, m.rank_id, m.sigma_id, "train_flame");

  Eigen::MatrixXd W0;
  initial_rig(m.T_bar, guess_jaw(meshes, n_id, n_exp, m.T_bar), W0, m.J_bar);
  m.J_regressor = joint_regressor(m.T_bar, m.J_bar);
  const std::vector<std::array<int, 2>> edges = mesh_edges(int(V), faces);

  // The training meshes with an expression (j >= 1); each identity's neutral is its own template
  // (FLAME's personalised template per subject) and its joints are regressed from it.
  const int N = n_id * (n_exp - 1);
  std::vector<flame::PoseState> pose(static_cast<size_t>(N));
  std::vector<flame::Joints> joints(static_cast<size_t>(n_id));
  std::vector<Eigen::VectorXd> templates(static_cast<size_t>(n_id));
  for (int i = 0; i < n_id; ++i) {
    templates[size_t(i)] = neutrals.col(i);
    joints[size_t(i)] = regress(m.J_regressor, templates[size_t(i)]);
  }
  auto target = [&](int n) { return meshes.col((n / (n_exp - 1)) * n_exp + n % (n_exp - 1) + 1); };
  auto shape = [&](int n, const Eigen::MatrixXd& W) {
    flame::SkinnedShape s;
    s.rest0 = &templates[size_t(n / (n_exp - 1))];
    s.joints0 = joints[size_t(n / (n_exp - 1))];
    s.E = &m.E;
    s.W = &W;
    return s;
  };

  // Logits of the weights; the initial weights kept off 0 so that every logit is finite.
  nn::ParamStore<double> store;
  ag::Tensor<double> logits({V, kJoints});
  for (Eigen::Index v = 0; v < V; ++v)
    for (int k = 0; k < kJoints; ++k) logits[v * kJoints + k] = std::log(std::max(W0(v, k), 1e-3));
  store.add("W.logits", logits);
  nn::Adam<double> adam(store, nn::AdamConfig{opt.weight_lr, 0.9, 0.999, 1e-8, 0.0});
  auto current_weights = [&] {
    const double* l = store.values();
    Eigen::MatrixXd W(V, kJoints);
    for (Eigen::Index v = 0; v < V; ++v)
      for (int k = 0; k < kJoints; ++k) W(v, k) = std::exp(l[v * kJoints + k]);
    return simplex_rows(W);
  };
  m.E.resize(D, 0);
  Eigen::MatrixXd W = current_weights();
  auto unposed_basis = [&] {  // E and psi from the unposed residuals (FLAME's expression space)
    Eigen::MatrixXd R(D, N);
#pragma omp parallel for schedule(static)
    for (int n = 0; n < N; ++n) {
      const flame::SkinnedShape s = shape(n, W);
      flame::PoseState p0 = pose[size_t(n)];
      p0.psi.resize(0);
      R.col(n) = flame::unskin(target(n), W, flame::state_chain(s, p0)) - *s.rest0;
    }
    m.E = principal_directions(R, m.rank_exp, m.sigma_exp, "train_flame");
    for (int n = 0; n < N; ++n) pose[size_t(n)].psi = m.E.transpose() * R.col(n);
  };

  for (int round = 0; round < opt.rounds; ++round) {
    // 1. Pose (and expression, once E exists) of every training mesh, from the last round's.
    std::vector<double> cost(static_cast<size_t>(N));
#pragma omp parallel for schedule(static)
    for (int n = 0; n < N; ++n)
      flame::levenberg_marquardt(shape(n, W), target(n), pose[size_t(n)], opt.fit_iterations, &cost[size_t(n)]);
    m.pose_rms.push_back(std::sqrt(std::accumulate(cost.begin(), cost.end(), 0.0) / double(N * V)));
    // 2. The expression basis of the unposed residuals, so that W is learnt with expressions explained.
    unposed_basis();
    // 3. W by Adam: mean squared vertex error of every training mesh at its fitted pose and
    //    expression, plus the smoothness prior.
    ag::Tensor<double> X({N, V, 3}), G({N, kJoints, 3, 4}), Y({N, V, 3});
    for (int n = 0; n < N; ++n) {
      const flame::SkinnedShape s = shape(n, W);
      const flame::Chain c = flame::state_chain(s, pose[size_t(n)]);
      Eigen::Map<Eigen::VectorXd>(X.data() + n * 3 * V, 3 * V) = flame::rest_shape(s, pose[size_t(n)]);
      Eigen::Map<Eigen::VectorXd>(Y.data() + n * 3 * V, 3 * V) = target(n);
      for (int k = 0; k < kJoints; ++k)
        for (int r = 0; r < 3; ++r) {
          double* row = G.data() + ((n * kJoints + k) * 3 + r) * 4;
          for (int a = 0; a < 3; ++a) row[a] = c.Rw[size_t(k)](r, a);
          row[3] = c.o[size_t(k)](r);
        }
    }
    const auto Xv = ag::constant(std::move(X)), Gv = ag::constant(std::move(G)), Yv = ag::constant(std::move(Y));
    const double lambda = edges.empty() ? 0.0 : opt.smoothness / double(edges.size());
    double data_mse = 0;
    for (int step = 0; step <= opt.weight_steps; ++step) {
      store.zero_grad();
      const auto Wv = flame::softmax_rows(store.var("W.logits"));
      const auto data = ag::mean(ag::square(ag::sub(flame::lbs(Wv, Xv, Gv), Yv)));
      data_mse = data.value()[0];
      if (step == opt.weight_steps) break;  // the last pass only measures
      ag::backward(ag::add(data, ag::scale(flame::edge_smoothness(Wv, edges), lambda)));
      adam.step();
    }
    ag::clear_tape<double>();
    m.weights_rms.push_back(std::sqrt(3 * data_mse));
    W = current_weights();
  }
  unposed_basis();  // E of the final weights
  m.W = W;
  Eigen::MatrixXd basis(D, m.rank_id + m.rank_exp);
  basis << m.S, m.E;
  m.basis = LeastSquares(basis);
  m.J_bar = regress(m.J_regressor, m.T_bar);
  m.JS.resize(3 * kJoints, m.rank_id);
  for (int b = 0; b < m.rank_id; ++b) {
    const flame::Joints dJ = regress(m.J_regressor, m.S.col(b));
    for (int k = 0; k < kJoints; ++k) m.JS.block(3 * k, b, 3, 1) = dJ.row(k).transpose();
  }
  return m;
}

}  // namespace mg::baselines
