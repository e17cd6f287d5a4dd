// The trained FLAME-style model in use: M(beta, psi, theta), the per-mesh fit, the identity and
// expression meshes (training: flame_train.cpp).
#include "models/baselines/flame_model.hpp"

#include "autograd/base/error.hpp"

namespace mg::baselines {

flame::SkinnedShape flame_shape(const FlameModel& m) {
  flame::SkinnedShape s;
  s.rest0 = &m.T_bar;
  s.joints0 = m.J_bar;
  s.S = &m.S;
  s.JS = m.JS;
  s.E = &m.E;
  s.W = &m.W;
  return s;
}

namespace {

flame::PoseState state_of(const FlameModel& m, const Eigen::VectorXd& beta, const Eigen::VectorXd& psi,
                          const FlamePose& theta, const char* what) {
  if (beta.size() != m.rank_id || psi.size() != m.rank_exp)
    throw Error(msg(what, ": beta of size ", beta.size(), " and psi of size ", psi.size(), ", expected ", m.rank_id,
                    " and ", m.rank_exp));
  if (!beta.allFinite() || !psi.allFinite() || !theta.root.allFinite() || !theta.neck.allFinite() ||
      !theta.jaw.allFinite() || !theta.translation.allFinite())
    throw Error(msg(what, ": a non-finite weight or pose"));
  flame::PoseState p;
  p.beta = beta;
  p.psi = psi;
  p.R = {flame::rodrigues(theta.root), flame::rodrigues(theta.neck), flame::rodrigues(theta.jaw)};
  p.t = theta.translation;
  return p;
}

}  // namespace

Eigen::VectorXd flame_vertices(const FlameModel& m, const Eigen::VectorXd& beta, const Eigen::VectorXd& psi,
                               const FlamePose& theta) {
  return flame::skinned(flame_shape(m), state_of(m, beta, psi, theta, "flame_vertices"));
}

Eigen::VectorXd flame_identity_mesh(const FlameModel& m, const Eigen::VectorXd& beta) {
  return flame_vertices(m, beta, Eigen::VectorXd::Zero(m.rank_exp), FlamePose{});
}

Eigen::VectorXd flame_expression_mesh(const FlameModel& m, const Eigen::VectorXd& psi, const FlamePose& theta) {
  FlamePose local = theta;
  local.root.setZero();
  local.neck.setZero();
  local.translation.setZero();
  return flame_vertices(m, Eigen::VectorXd::Zero(m.rank_id), psi, local);
}

FlameFit fit_flame_mesh(const FlameModel& m, const Eigen::VectorXd& mesh) {
  if (mesh.size() != m.T_bar.size())
    throw Error(msg("fit_flame_mesh: mesh of length ", mesh.size(), ", expected 3V = ", m.T_bar.size()));
  if (!mesh.allFinite()) throw Error("fit_flame_mesh: mesh contains a non-finite coordinate");
  // At zero pose the model is linear: [S E] (beta; psi) = mesh - T_bar gives the start, from which
  // Levenberg-Marquardt finds the pose together with the weights.
  const Eigen::VectorXd bp = m.basis.solve(mesh - m.T_bar);
  flame::PoseState p;
  p.beta = bp.head(m.rank_id);
  p.psi = bp.tail(m.rank_exp);
  double cost = 0;
  FlameFit f;
  f.iterations = flame::levenberg_marquardt(flame_shape(m), mesh, p, m.fit_iterations, &cost);
  f.beta = p.beta;
  f.psi = p.psi;
  f.theta.root = flame::rotation_log(p.R[0]);
  f.theta.neck = flame::rotation_log(p.R[1]);
  f.theta.jaw = flame::rotation_log(p.R[2]);
  f.theta.translation = p.t;
  f.rms = std::sqrt(cost / double(m.n_vertices));
  return f;
}

}  // namespace mg::baselines
