// meshgrad.DrReference: the deformation representation of mesh/dr_encode.hpp and mesh/dr_decode.hpp.
#include <memory>
#include <mutex>

#include "mesh/dr_decode.hpp"
#include "mesh/dr_encode.hpp"
#include "python/common.hpp"

namespace mgpy {
namespace {

using mg::mesh::kDrDims;

// The reference (rings, cotangent weights, A_i^-1) is built in the constructor; the Laplacian is
// factored at the first decode, once, so an encode-only user never pays for it.
class PyDrReference {
 public:
  PyDrReference(const py::handle& V, const py::handle& F, bool normal_term) {
    mg::mesh::Vertices v = vertices(V, "DrReference: V");
    mg::mesh::Faces f = faces(F, "DrReference: F");
    mg::mesh::DrOptions opt;
    opt.normal_term = normal_term;
    py::gil_scoped_release nogil;
    ref_ = std::make_shared<mg::mesh::DrReference>(mg::mesh::make_dr_reference(v, f, opt));
  }

  py::ssize_t n() const { return ref_->n_vertices(); }

  py::array encode(const py::handle& obj) const {
    auto [a, batch] = geometry(obj, "DrReference.encode: V", n(), 3, true);
    const py::ssize_t V = n(), B = batch ? batch : 1;
    if (!batch) {
      mg::mesh::Features f;
      {
        py::gil_scoped_release nogil;
        f = mg::mesh::dr_encode(*ref_, copy_rows<mg::mesh::Vertices>(a.data(), V, 3));
      }
      return own(std::move(f), {V, kDrDims});
    }
    py::array_t<double> out({B, V, py::ssize_t(kDrDims)});
    double* dst = out.mutable_data();
    const double* src = a.data();
    {
      py::gil_scoped_release nogil;
      for (py::ssize_t b = 0; b < B; ++b) {
        mg::mesh::Features f = mg::mesh::dr_encode(*ref_, copy_rows<mg::mesh::Vertices>(src + b * V * 3, V, 3));
        std::memcpy(dst + b * V * kDrDims, f.data(), sizeof(double) * size_t(V * kDrDims));
      }
    }
    return out;
  }

  py::array decode(const py::handle& obj, int iterations, double tolerance) const {
    auto [a, batch] = geometry(obj, "DrReference.decode: dr", n(), kDrDims, true);
    if (iterations < 0 || iterations > 100)
      throw mg::UsageError(
          mg::msg("DrReference.decode: iterations ", iterations, " is out of range (expected 0..100)"));
    mg::mesh::DecodeOptions opt;
    opt.iterations = iterations;
    opt.tolerance = tolerance;
    const py::ssize_t V = n();
    const double* src = a.data();
    if (!batch) {
      mg::mesh::Vertices out;
      {
        py::gil_scoped_release nogil;
        out = decoder().decode(copy_rows<mg::mesh::Features>(src, V, kDrDims), opt);
      }
      return own_vertices(std::move(out));
    }
    py::array_t<double> out({batch, V, py::ssize_t(3)});
    double* dst = out.mutable_data();
    {
      py::gil_scoped_release nogil;
      std::vector<mg::mesh::Features> in;
      in.reserve(size_t(batch));
      for (py::ssize_t b = 0; b < batch; ++b)
        in.push_back(copy_rows<mg::mesh::Features>(src + b * V * kDrDims, V, kDrDims));
      std::vector<mg::mesh::Vertices> res = decoder().decode_batch(in, opt);
      for (py::ssize_t b = 0; b < batch; ++b)
        std::memcpy(dst + b * V * 3, res[size_t(b)].data(), sizeof(double) * size_t(V * 3));
    }
    return out;
  }

  py::array V() const { return view(ref_->V, {n(), 3}); }
  py::array F() const { return view(ref_->F, {py::ssize_t(ref_->F.rows()), 3}); }
  bool normal_term() const { return ref_->opt.normal_term; }

 private:
  // The Laplacian factor, built once (thread-safe; a failed factorisation is retried next time).
  const mg::mesh::DrDecoder& decoder() const {
    std::call_once(once_, [this] { dec_ = std::make_unique<mg::mesh::DrDecoder>(*ref_); });
    return *dec_;
  }
  // A read-only view of a matrix of the reference, kept alive by the shared pointer.
  template <typename Mat>
  py::array view(const Mat& m, std::vector<py::ssize_t> shape) const {
    auto* keep = new std::shared_ptr<mg::mesh::DrReference>(ref_);
    py::capsule cap(keep, [](void* q) { delete static_cast<std::shared_ptr<mg::mesh::DrReference>*>(q); });
    py::array a = py::array_t<typename Mat::Scalar>(shape, m.data(), cap);
    a.attr("setflags")(py::arg("write") = false);
    return a;
  }

  std::shared_ptr<mg::mesh::DrReference> ref_;
  mutable std::once_flag once_;
  mutable std::unique_ptr<mg::mesh::DrDecoder> dec_;
};

}  // namespace

void bind_dr(py::module_& m) {
  py::class_<PyDrReference>(
      m, "DrReference",
      "The deformation representation (DR, paper §3.1; docs/dr.md) relative to a reference mesh.\n\n"
      "DrReference(V, F, normal_term=True): V float64 (#V, 3), F integer (#F, 3). The 1-rings,\n"
      "cotangent weights and per-vertex 3x3 inverses are computed once here; the Laplacian used\n"
      "by decode is factored once, at the first decode. Raises meshgrad.Error on a defective\n"
      "mesh or a vertex whose cotangent weights are all zero.")
      .def(py::init<const py::handle&, const py::handle&, bool>(), py::arg("V"), py::arg("F"),
           py::arg("normal_term") = true)
      .def("encode", &PyDrReference::encode, py::arg("V"),
           "encode(V) -> dr\n\n"
           "DR of a mesh with the reference's topology: V (#V, 3) -> (#V, 9) float64, per vertex\n"
           "[S00-1, S01, S02, S11-1, S12, S22-1, theta*wx, theta*wy, theta*wz]; batched (B, #V, 3) ->\n"
           "(B, #V, 9). The same numbers as `meshgrad dr encode`. The GIL is released.")
      .def("decode", &PyDrReference::decode, py::arg("dr"), py::arg("iterations") = 2, py::arg("tolerance") = 1e-7,
           "decode(dr, iterations=2, tolerance=1e-7) -> V\n\n"
           "The mesh whose DR is dr: (#V, 9) -> (#V, 3) float64 with the reference's centroid; batched\n"
           "(B, #V, 9) -> (B, #V, 3) (one mesh per thread, each identical to its single decode).\n"
           "iterations: refinement steps after the least-squares solve (0..100, 0 = plain solve, as\n"
           "`meshgrad dr decode --iterations`). Raises meshgrad.Error on NaN/Inf. The GIL is released.")
      .def_property_readonly("V", &PyDrReference::V, "The reference positions, (#V, 3) float64 (read-only view).")
      .def_property_readonly("F", &PyDrReference::F, "The reference faces, (#F, 3) int32 (read-only view).")
      .def_property_readonly("n_vertices", &PyDrReference::n, "Number of vertices #V.")
      .def_property_readonly("normal_term", &PyDrReference::normal_term, "Whether the normal term of docs/dr.md is on.")
      .def("__repr__", [](const PyDrReference& r) {
        return mg::msg("DrReference(n_vertices=", r.n(), ", normal_term=", r.normal_term() ? "True" : "False", ")");
      });
}

}  // namespace mgpy
