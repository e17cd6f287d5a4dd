// meshgrad.metrics: E_avd, E_sed and the Kabsch alignment `meshgrad eval` uses
// (mesh/metrics.hpp, mesh/spatial_edge_difference.hpp, mesh/rigid_align.hpp).
#include <Eigen/Core>

#include "mesh/metrics.hpp"
#include "mesh/rigid_align.hpp"
#include "mesh/spatial_edge_difference.hpp"
#include "python/common.hpp"

namespace mgpy {
namespace {

using mg::mesh::Vertices;

// Y's shape must be X's: the messages name both.
Vertices second(const py::handle& obj, const std::string& what, const Vertices& X) {
  return vertices(obj, what, X.rows());
}

double avd(const py::handle& a, const py::handle& b, const py::object& sub) {
  Vertices X = vertices(a, "average_vertex_distance: V");
  Vertices Y = second(b, "average_vertex_distance: V2", X);
  std::vector<int> s = subset(sub, "average_vertex_distance: subset");
  py::gil_scoped_release nogil;
  return mg::mesh::average_vertex_distance(X, Y, s);
}

py::tuple sed(const py::handle& a, const py::handle& b, const py::handle& f) {
  Vertices X = vertices(a, "spatial_edge_difference: V");
  Vertices Y = second(b, "spatial_edge_difference: V2", X);
  mg::mesh::Faces F = faces(f, "spatial_edge_difference: F");
  mg::mesh::SpatialEdgeDifference r;
  {
    py::gil_scoped_release nogil;
    r = mg::mesh::spatial_edge_difference(X, Y, F);
  }
  const py::ssize_t n = r.sigma.size();
  return py::make_tuple(r.mean, own(std::move(r.sigma), {n}));
}

py::tuple rigid(const py::handle& a, const py::handle& b, const py::object& sub, bool with_scale) {
  Vertices X = vertices(a, "rigid_align: X");
  Vertices Y = second(b, "rigid_align: Y", X);
  std::vector<int> s = subset(sub, "rigid_align: subset");
  mg::mesh::RigidTransform T;
  {
    py::gil_scoped_release nogil;
    T = mg::mesh::rigid_align(X, Y, s, with_scale);
  }
  Eigen::Matrix<double, 3, 3, Eigen::RowMajor> R = T.R;
  Eigen::RowVector3d t = T.t;
  py::array Ra = own(std::move(R), {3, 3}), ta = own(std::move(t), {3});
  if (with_scale) return py::make_tuple(Ra, ta, T.s);
  return py::make_tuple(Ra, ta);
}

py::array align(const py::handle& a, const py::handle& b, const py::object& sub, bool with_scale) {
  Vertices X = vertices(a, "align_to: X");
  Vertices Y = second(b, "align_to: Y", X);
  std::vector<int> s = subset(sub, "align_to: subset");
  Vertices out;
  {
    py::gil_scoped_release nogil;
    out = mg::mesh::align_to(X, Y, s, with_scale);
  }
  return own_vertices(std::move(out));
}

}  // namespace

void bind_metrics(py::module_& m) {
  m.def("average_vertex_distance", &avd, py::arg("V"), py::arg("V2"), py::arg("subset") = py::none(),
        "average_vertex_distance(V, V2, subset=None) -> float\n\n"
        "E_avd (paper §4.2.1): the mean over vertices of |V_i - V2_i|, in the positions' units (mm).\n"
        "V, V2 (#V, 3); subset: optional vertex indices (the authors' front-face E_avd), None = all.");
  m.def("spatial_edge_difference", &sed, py::arg("V"), py::arg("V2"), py::arg("F"),
        "spatial_edge_difference(V, V2, F) -> (E_sed, sigma)\n\n"
        "E_sed (paper eq. 7-8), dimensionless: per vertex sigma(v_i), the edge-length-weighted standard\n"
        "deviation of the relative edge changes ||e|-|e'||/|e| over its 1-ring (weights from V, the\n"
        "original), and their mean E_sed. Returns (float, (#V,) float64).");
  m.def("rigid_align", &rigid, py::arg("X"), py::arg("Y"), py::arg("subset") = py::none(),
        py::arg("with_scale") = false,
        "rigid_align(X, Y, subset=None, with_scale=False) -> (R, t) or (R, t, s)\n\n"
        "Kabsch / Umeyama: the proper rotation R (3, 3), translation t (3,) (and with with_scale the uniform\n"
        "scale s) minimising sum_i |s R X_i + t - Y_i|^2 over subset (None = all vertices). Rows map as\n"
        "X @ R.T * s + t. Raises meshgrad.Error on fewer than 3 or collinear points.");
  m.def("align_to", &align, py::arg("X"), py::arg("Y"), py::arg("subset") = py::none(), py::arg("with_scale") = false,
        "align_to(X, Y, subset=None, with_scale=False) -> X_aligned\n\n"
        "X moved onto Y by rigid_align(X, Y, subset, with_scale): (#V, 3). `meshgrad eval`'s authors'\n"
        "protocol aligns each reconstruction to its original this way over the front-face subset.");
}

}  // namespace mgpy
