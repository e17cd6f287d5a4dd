#include "models/baselines/flame_kinematics.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>

namespace mg::baselines::flame {

Eigen::Matrix3d rodrigues(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  if (angle == 0) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

Eigen::Vector3d rotation_log(const Eigen::Matrix3d& R) {
  // Through the quaternion (Eigen::AngleAxis): accurate near 0 and near pi, where acos of the
  // trace loses digits.
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

Chain chain(const Rotations& R, const Joints& J, const Eigen::Vector3d& t) {
  Chain c;
  for (int k = 0; k < kJoints; ++k) {
    const Eigen::Vector3d Jk = J.row(k).transpose();
    if (k == 0) {
      c.Rw[0] = R[0];
      c.p[0] = Jk + t;
    } else {
      c.Rw[k] = c.Rw[k - 1] * R[k];
      c.p[k] = c.p[k - 1] + c.Rw[k - 1] * (Jk - J.row(k - 1).transpose());
    }
    const Eigen::Matrix3d prev = k == 0 ? Eigen::Matrix3d::Identity() : c.Rw[k - 1];
    c.o[k] = (k == 0 ? t : c.o[k - 1]) + (prev - c.Rw[k]) * Jk;
  }
  return c;
}

namespace {

// Vertex v's blended transform: B = sum_k W(v, k) Rw_k, o = sum_k W(v, k) o_k.
void blend(const Eigen::MatrixXd& W, const Chain& c, Eigen::Index v, Eigen::Matrix3d& B, Eigen::Vector3d& o) {
  B.setZero();
  o.setZero();
  for (int k = 0; k < kJoints; ++k) {
    B += W(v, k) * c.Rw[k];
    o += W(v, k) * c.o[k];
  }
}

}  // namespace

Eigen::VectorXd skin(const Eigen::VectorXd& x, const Eigen::MatrixXd& W, const Chain& c) {
  Eigen::VectorXd y(x.size());
  Eigen::Matrix3d B;
  Eigen::Vector3d o;
  for (Eigen::Index v = 0; v < W.rows(); ++v) {
    blend(W, c, v, B, o);
    y.segment<3>(3 * v) = B * x.segment<3>(3 * v) + o;
  }
  return y;
}

Eigen::VectorXd unskin(const Eigen::VectorXd& y, const Eigen::MatrixXd& W, const Chain& c) {
  Eigen::VectorXd x(y.size());
  Eigen::Matrix3d B;
  Eigen::Vector3d o;
  for (Eigen::Index v = 0; v < W.rows(); ++v) {
    blend(W, c, v, B, o);
    x.segment<3>(3 * v) = B.inverse() * (y.segment<3>(3 * v) - o);
  }
  return x;
}

Eigen::MatrixXd skin_jacobian(const Eigen::VectorXd& x, const Eigen::MatrixXd& W, const Chain& c,
                              const Eigen::MatrixXd* S, const Eigen::MatrixXd& JS, const Eigen::MatrixXd* E) {
  const Eigen::Index V = W.rows(), nb = S ? S->cols() : 0, ne = E ? E->cols() : 0;
  Eigen::MatrixXd Jm(3 * V, nb + ne + 3 * kJoints + 3);
  // The joints move with beta: o_m = t + sum_{l <= m} (Rw_{l-1} - Rw_l) J_l (Rw_{-1} = I), so
  // d y_v / d beta through the joints is sum_l (sum_{m >= l} W(v, m)) (Rw_{l-1} - Rw_l) dJ_l/d beta.
  std::array<Eigen::MatrixXd, kJoints> M;
  for (int l = 0; l < kJoints && nb > 0; ++l) {
    const Eigen::Matrix3d prev = l == 0 ? Eigen::Matrix3d::Identity() : c.Rw[l - 1];
    M[l] = (prev - c.Rw[l]) * JS.middleRows(3 * l, 3);
  }
  for (Eigen::Index v = 0; v < V; ++v) {
    const Eigen::Vector3d xv = x.segment<3>(3 * v);
    std::array<Eigen::Vector3d, kJoints> Y;  // sum_{m >= k} W(v, m) A_m(x_v)
    std::array<double, kJoints> s;           // sum_{m >= k} W(v, m)
    Eigen::Vector3d acc = Eigen::Vector3d::Zero();
    double sacc = 0;
    Eigen::Matrix3d B = Eigen::Matrix3d::Zero();
    for (int k = kJoints - 1; k >= 0; --k) {
      acc += W(v, k) * (c.Rw[k] * xv + c.o[k]);
      sacc += W(v, k);
      Y[k] = acc;
      s[k] = sacc;
      B += W(v, k) * c.Rw[k];
    }
    auto rows = Jm.middleRows(3 * v, 3);
    if (nb > 0) {
      Eigen::MatrixXd jb = B * S->middleRows(3 * v, 3);
      for (int l = 0; l < kJoints; ++l) jb += s[l] * M[l];
      rows.leftCols(nb) = jb;
    }
    if (ne > 0) rows.middleCols(nb, ne) = B * E->middleRows(3 * v, 3);
    for (int k = 0; k < kJoints; ++k) {
      const Eigen::Vector3d arm = Y[k] - s[k] * c.p[k];
      for (int a = 0; a < 3; ++a) rows.col(nb + ne + 3 * k + a) = c.Rw[k].col(a).cross(arm);
    }
    rows.rightCols(3) = s[0] * Eigen::Matrix3d::Identity();
  }
  return Jm;
}

Eigen::VectorXd rest_shape(const SkinnedShape& s, const PoseState& p) {
  Eigen::VectorXd x = *s.rest0;
  if (s.S && p.beta.size() > 0) x += *s.S * p.beta;
  if (s.E && p.psi.size() > 0) x += *s.E * p.psi;
  return x;
}

Chain state_chain(const SkinnedShape& s, const PoseState& p) {
  Joints J = s.joints0;
  if (s.S && p.beta.size() > 0) {
    const Eigen::VectorXd dJ = s.JS * p.beta;
    for (int k = 0; k < kJoints; ++k) J.row(k) += dJ.segment<3>(3 * k).transpose();
  }
  return chain(p.R, J, p.t);
}

Eigen::VectorXd skinned(const SkinnedShape& s, const PoseState& p) {
  return skin(rest_shape(s, p), *s.W, state_chain(s, p));
}

namespace {

// p moved by the step delta = (beta, psi, d_0, d_1, d_2, t).
PoseState stepped(const PoseState& p, const Eigen::VectorXd& delta) {
  PoseState q = p;
  const Eigen::Index nb = p.beta.size(), ne = p.psi.size();
  q.beta += delta.head(nb);
  q.psi += delta.segment(nb, ne);
  for (int k = 0; k < kJoints; ++k) q.R[k] = p.R[k] * rodrigues(delta.segment<3>(nb + ne + 3 * k));
  q.t += delta.tail<3>();
  return q;
}

}  // namespace

int levenberg_marquardt(const SkinnedShape& s, const Eigen::VectorXd& target, PoseState& p, int max_iterations,
                        double* cost) {
  const Eigen::MatrixXd* S = p.beta.size() > 0 ? s.S : nullptr;
  const Eigen::MatrixXd* E = p.psi.size() > 0 ? s.E : nullptr;
  const double floor = 1e-30 * target.squaredNorm();
  Eigen::VectorXd x = rest_shape(s, p);
  Chain c = state_chain(s, p);
  double f = (skin(x, *s.W, c) - target).squaredNorm();
  double lambda = 1e-4;
  int it = 0;
  for (; it < max_iterations && f > floor; ++it) {
    const Eigen::MatrixXd Jm = skin_jacobian(x, *s.W, c, S, s.JS, E);
    const Eigen::VectorXd r = skin(x, *s.W, c) - target;
    const Eigen::MatrixXd H = Jm.transpose() * Jm;
    const Eigen::VectorXd g = Jm.transpose() * r;
    const Eigen::VectorXd d = H.diagonal().cwiseMax(1e-12 * H.diagonal().maxCoeff());
    bool accepted = false;
    double f_new = f;
    PoseState q;
    while (!accepted && lambda < 1e16) {
      Eigen::MatrixXd A = H;
      A.diagonal() += lambda * d;
      q = stepped(p, A.ldlt().solve(-g));
      f_new = (skinned(s, q) - target).squaredNorm();
      if (f_new < f) accepted = true;
      else lambda *= 4;
    }
    if (!accepted) break;  // no step lowers the cost: a minimum to rounding
    lambda = std::max(lambda / 3, 1e-12);
    const bool small = f - f_new <= 1e-15 * f;
    p = q;
    f = f_new;
    x = rest_shape(s, p);
    c = state_chain(s, p);
    if (small) {
      ++it;
      break;
    }
  }
  if (cost) *cost = f;
  return it;
}

}  // namespace mg::baselines::flame
