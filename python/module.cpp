// The Python module meshgrad._meshgrad (re-exported by the package meshgrad, docs/python.md):
// exceptions, mesh I/O, and the other bindings (dr.cpp, model.cpp, metrics.cpp).
#include <string>

#include "mesh/io.hpp"
#include "python/common.hpp"

namespace mgpy {

PyObject* error_type = nullptr;  // meshgrad.Error and meshgrad.UsageError, set at import
PyObject* usage_type = nullptr;

namespace {

py::tuple read_mesh(const std::string& path, bool validate) {
  mg::mesh::Mesh m;
  {
    py::gil_scoped_release nogil;
    mg::mesh::ReadOptions opt;
    opt.validate = validate;
    m = mg::mesh::read_mesh(path, opt);
  }
  const py::ssize_t nf = m.F.rows();
  return py::make_tuple(own_vertices(std::move(m.V)), own(std::move(m.F), {nf, 3}));
}

void write_mesh(const std::string& path, const py::handle& V, const py::handle& F) {
  mg::mesh::Mesh m;
  m.V = vertices(V, "write_mesh: V");
  m.F = faces(F, "write_mesh: F");
  py::gil_scoped_release nogil;
  mg::mesh::write_mesh(path, m);
}

}  // namespace
}  // namespace mgpy

PYBIND11_MODULE(_meshgrad, m) {
  namespace py = pybind11;
  m.doc() = "meshgrad: the deformation representation (DR) of 3D face meshes, trained disentangling models "
            "(Jiang et al., CVPR 2019) and their metrics, on numpy arrays. Geometry is float64 (#V, 3), faces "
            "int32 (#F, 3), 0-based. See docs/python.md.";
  m.attr("__version__") = MESHGRAD_VERSION;

  // Translators run newest first: UsageError (a subclass of mg::Error) must be registered last.
  // Leaked on purpose: a static py::object would be released after the interpreter is gone.
  auto* error = new py::exception<mg::Error>(m, "Error", PyExc_RuntimeError);
  auto* usage = new py::exception<mg::UsageError>(m, "UsageError", PyExc_ValueError);
  error->attr("__doc__") = "A meshgrad runtime error (a bad file, a defective mesh, a failed solve); a RuntimeError.";
  usage->attr("__doc__") = "A wrong argument (shape, dtype, range); a ValueError. Messages name what was expected.";
  mgpy::error_type = error->ptr();
  mgpy::usage_type = usage->ptr();
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const mg::UsageError& e) { PyErr_SetString(mgpy::usage_type, e.what()); } catch (const mg::Error& e) {
      PyErr_SetString(mgpy::error_type, e.what());
    }
  });

  m.def("read_mesh", &mgpy::read_mesh, py::arg("path"), py::arg("validate") = true,
        "read_mesh(path, validate=True) -> (V, F)\n\n"
        "Reads an .obj, .off or .ply triangle mesh (polygons fan-triangulated, vertex order kept).\n"
        "Returns V, float64 (#V, 3), and F, int32 (#F, 3), 0-based. validate=True also checks finite\n"
        "coordinates, index ranges, zero-area and non-manifold faces. Raises meshgrad.Error (a\n"
        "RuntimeError) naming the file and the first offending element.");
  m.def("write_mesh", &mgpy::write_mesh, py::arg("path"), py::arg("V"), py::arg("F"),
        "write_mesh(path, V, F) -> None\n\n"
        "Writes V (#V, 3) and F (#F, 3) by the extension of path (.obj, .off, .ply), atomically.\n"
        "Raises meshgrad.UsageError (ValueError) on a bad shape or dtype, meshgrad.Error on an\n"
        "unknown extension or an inconsistent mesh.");

  mgpy::bind_dr(m);
  mgpy::bind_model(m);
  py::module_ metrics = m.def_submodule("metrics", "E_avd, E_sed and the rigid alignment used by `meshgrad eval`.");
  mgpy::bind_metrics(metrics);
}
