#include "models/data/face_regions.hpp"

#include <algorithm>
#include <cmath>

#include "autograd/base/error.hpp"
#include "mesh/topology.hpp"

namespace mg::data {

namespace {

Eigen::Vector3d centroid(const mesh::Vertices& V, const std::vector<int>& idx) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (int v : idx) c += V.row(v).transpose();
  return c / double(idx.size());
}

double smoothstep01(double t) {
  t = std::clamp(t, 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

}  // namespace

FaceLandmarks find_face_landmarks(const mesh::Mesh& generic) {
  const mesh::Vertices& V = generic.V;
  auto loops = mesh::boundary_loops(generic.F);
  if (loops.size() != 4)
    throw Error(
        msg("face landmarks: expected the ICT face's 4 boundary loops (outline, mouth, 2 eyes), found ", loops.size()));
  // The outline is the longest loop; of the other three the mouth is the one nearest x = 0.
  std::sort(loops.begin(), loops.end(),
            [](auto& a, auto& b) { return a.size() > b.size() || (a.size() == b.size() && a[0] < b[0]); });
  std::vector<Eigen::Vector3d> c;
  for (size_t l = 1; l < 4; ++l) c.push_back(centroid(V, loops[l]));
  size_t mouth = 0;
  for (size_t l = 1; l < 3; ++l)
    if (std::abs(c[l].x()) < std::abs(c[mouth].x())) mouth = l;
  FaceLandmarks f;
  f.mouth = c[mouth];
  std::vector<Eigen::Vector3d> eyes;
  for (size_t l = 0; l < 3; ++l)
    if (l != mouth) eyes.push_back(c[l]);
  if (eyes[0].x() < eyes[1].x()) std::swap(eyes[0], eyes[1]);
  f.eye_left = eyes[0];
  f.eye_right = eyes[1];
  f.eye_mouth = 0.5 * (f.eye_left.y() + f.eye_right.y()) - f.mouth.y();
  if (!(f.eye_left.x() > 0 && f.eye_right.x() < 0 && f.eye_mouth > 0))
    throw Error("face landmarks: the eye and mouth holes are not where the ICT face has them (+y up, +x left)");
  V.col(2).maxCoeff(&f.nose_tip_vertex);
  f.nose_tip = V.row(f.nose_tip_vertex).transpose();
  const double x_max = V.col(0).cwiseAbs().maxCoeff();
  for (int v = 0; v < V.rows(); ++v)
    if (std::abs(V(v, 0)) >= kEarFraction * x_max) f.ears.push_back(v);
  return f;
}

JawHinge find_jaw_hinge(const IctModel& model, const FaceLandmarks& f) {
  const mesh::Vertices& V = model.neutral.V;
  JawHinge h;
  double z_front = -1e300;
  for (int v : f.ears) z_front = std::max(z_front, V(v, 2));
  Eigen::Vector3d ears = centroid(V, f.ears);
  h.point = {0.0, ears.y() - kHingeBelowEars * f.eye_mouth, z_front + kHingeInFrontOfEars * f.eye_mouth};
  for (auto& mode : model.identity) {
    Eigen::Vector3d s = centroid(mode, f.ears);
    h.mode_shift.push_back({0.0, s.y(), s.z()});
  }
  const mesh::Vertices& jaw = model.expression[size_t(model.expression_index("jawOpen"))];
  Eigen::VectorXd m = jaw.rowwise().norm();
  const double m_max = m.maxCoeff();
  if (!(m_max > 0)) throw Error("jaw hinge: the jawOpen blendshape does not move any vertex");
  h.weight.resize(V.rows());
  for (int v = 0; v < V.rows(); ++v)
    h.weight[v] =
        V(v, 2) < h.point.z() ? 0.0 : smoothstep01((m[v] / m_max - kJawWeightLo) / (kJawWeightHi - kJawWeightLo));
  return h;
}

std::vector<int> front_face_vertices(const mesh::Vertices& generic, const FaceLandmarks& f) {
  const double r = kFrontFaceRadius * f.eye_mouth;
  std::vector<int> out;
  for (int v = 0; v < generic.rows(); ++v)
    if ((generic.row(v).transpose() - f.nose_tip).norm() <= r) out.push_back(v);
  return out;
}

mesh::Vertices rotate_jaw(const mesh::Vertices& V, const Eigen::Vector3d& hinge, const Eigen::VectorXd& weight,
                          double angle) {
  if (weight.size() != V.rows())
    throw Error(msg("rotate_jaw: ", weight.size(), " weights for ", V.rows(), " vertices"));
  mesh::Vertices out = V;
  for (int v = 0; v < V.rows(); ++v) {
    const double b = weight[v];
    if (b == 0.0) continue;
    // R_x(a): y' = y cos a − z sin a, z' = y sin a + z cos a. Positive a turns +y towards +z, so
    // a point in front of the hinge (z > 0) goes down: the jaw opens.
    const double a = b * angle, c = std::cos(a), s = std::sin(a);
    const double y = V(v, 1) - hinge.y(), z = V(v, 2) - hinge.z();
    out(v, 1) = hinge.y() + c * y - s * z;
    out(v, 2) = hinge.z() + s * y + c * z;
  }
  return out;
}

}  // namespace mg::data
