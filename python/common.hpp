#pragma once
// Shared by the binding files of the Python module: numpy <-> Eigen conversion with shape checks.
//
// Inputs: the C++ API takes owning row-major Eigen matrices (mesh/types.hpp) by const reference, so
// an input array is copied once into one (a memcpy when it is already C-contiguous float64; other
// dtypes and layouts are converted by numpy first). Outputs are never copied: the Eigen matrix a
// C++ function returns is moved to the heap and the numpy array is a view of its buffer that owns
// it (a capsule), so V.data() of the result is the C++ result's memory.
// Shape errors are mg::UsageError (Python: meshgrad.UsageError, a ValueError) naming the argument,
// the shape received and the shape expected.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstdint>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "autograd/base/error.hpp"
#include "mesh/types.hpp"

namespace mgpy {

namespace py = pybind11;
using F64 = py::array_t<double, py::array::c_style | py::array::forcecast>;
using F32 = py::array_t<float, py::array::c_style | py::array::forcecast>;

inline std::string shape_of(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

// A numeric array as C-contiguous T. Refuses objects numpy cannot convert, and booleans or strings.
template <typename T>
py::array_t<T, py::array::c_style | py::array::forcecast> as_array(const py::handle& obj, const std::string& what,
                                                                   const std::string& expected) {
  py::array raw = py::array::ensure(obj);
  if (!raw) {
    PyErr_Clear();
    throw mg::UsageError(mg::msg(what, ": expected a numeric array of shape ", expected, ", got a ",
                                 std::string(py::str(py::type::of(obj).attr("__name__")))));
  }
  const char kind = raw.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u')
    throw mg::UsageError(mg::msg(what, ": expected a numeric array of shape ", expected, ", got dtype ",
                                 std::string(py::str(raw.dtype()))));
  return py::array_t<T, py::array::c_style | py::array::forcecast>::ensure(raw);
}

// A (rows, cols) float64 array, or a batch (B, rows, cols) when allow_batch. rows < 0: any number
// (at least 1). Returns the array and the batch size (0 = not batched).
inline std::pair<F64, py::ssize_t> geometry(const py::handle& obj, const std::string& what, py::ssize_t rows,
                                            py::ssize_t cols, bool allow_batch) {
  const std::string r = rows < 0 ? "N" : std::to_string(rows), c = std::to_string(cols);
  const std::string expected = "(" + r + ", " + c + ")" + (allow_batch ? " or (B, " + r + ", " + c + ")" : "");
  F64 a = as_array<double>(obj, what, expected);
  const bool batched = allow_batch && a.ndim() == 3;
  const bool ok = (a.ndim() == 2 || batched) && a.shape(a.ndim() - 1) == cols &&
                  (rows < 0 ? a.shape(a.ndim() - 2) > 0 : a.shape(a.ndim() - 2) == rows);
  if (!ok) throw mg::UsageError(mg::msg(what, ": shape ", shape_of(a), ", expected ", expected));
  return {a, batched ? a.shape(0) : 0};
}

// Rows [first, first + rows) of a C-contiguous (.., cols) array as an owning row-major matrix.
template <typename Mat>
Mat copy_rows(const double* data, py::ssize_t rows, py::ssize_t cols) {
  Mat m(rows, cols);
  std::memcpy(m.data(), data, sizeof(double) * size_t(rows * cols));
  return m;
}

inline mg::mesh::Vertices vertices(const py::handle& obj, const std::string& what, py::ssize_t rows = -1) {
  auto [a, b] = geometry(obj, what, rows, 3, false);
  (void)b;
  return copy_rows<mg::mesh::Vertices>(a.data(), a.shape(0), 3);
}

// An (F, 3) integer array of vertex indices (int32 or int64; other integer types are converted).
inline mg::mesh::Faces faces(const py::handle& obj, const std::string& what) {
  py::array raw = py::array::ensure(obj);
  if (!raw || (raw.dtype().kind() != 'i' && raw.dtype().kind() != 'u')) {
    PyErr_Clear();
    throw mg::UsageError(mg::msg(what, ": expected an integer array of shape (F, 3) (int32 or int64)",
                                 raw ? ", got dtype " + std::string(py::str(raw.dtype())) : std::string()));
  }
  auto a = py::array_t<int64_t, py::array::c_style | py::array::forcecast>::ensure(raw);
  if (a.ndim() != 2 || a.shape(1) != 3)
    throw mg::UsageError(mg::msg(what, ": shape ", shape_of(a), ", expected (F, 3)"));
  mg::mesh::Faces F(a.shape(0), 3);
  const int64_t* p = a.data();
  for (py::ssize_t i = 0; i < a.size(); ++i) {
    if (p[i] < 0 || p[i] > INT32_MAX)
      throw mg::UsageError(mg::msg(what, ": index ", p[i], " at face ", i / 3, " is out of range (expected >= 0)"));
    F.data()[i] = int(p[i]);
  }
  return F;
}

// Optional vertex subset (None or a 1-D integer sequence).
inline std::vector<int> subset(const py::object& obj, const std::string& what) {
  std::vector<int> out;
  if (obj.is_none()) return out;
  py::array raw = py::array::ensure(obj);
  if (!raw || (raw.dtype().kind() != 'i' && raw.dtype().kind() != 'u') || raw.ndim() != 1) {
    PyErr_Clear();
    throw mg::UsageError(mg::msg(what, ": expected None or a 1-D integer array of vertex indices"));
  }
  auto a = py::array_t<int64_t, py::array::c_style | py::array::forcecast>::ensure(raw);
  for (py::ssize_t i = 0; i < a.size(); ++i) {
    if (a.data()[i] < 0 || a.data()[i] > INT32_MAX)
      throw mg::UsageError(mg::msg(what, ": index ", a.data()[i], " is out of range (expected >= 0)"));
    out.push_back(int(a.data()[i]));
  }
  return out;
}

// The numpy view of a C++ result that owns it (no copy). shape must cover m's elements.
template <typename Mat>
py::array own(Mat&& m, std::vector<py::ssize_t> shape) {
  using M = std::decay_t<Mat>;
  using T = typename M::Scalar;
  auto* p = new M(std::forward<Mat>(m));
  py::capsule keep(p, [](void* q) { delete static_cast<M*>(q); });
  return py::array_t<T>(shape, p->data(), keep);
}

inline py::array own_vertices(mg::mesh::Vertices&& V) {
  const py::ssize_t n = V.rows();
  return own(std::move(V), {n, 3});
}

inline py::array own_vector(std::vector<float>&& v) {
  auto* p = new std::vector<float>(std::move(v));
  py::capsule keep(p, [](void* q) { delete static_cast<std::vector<float>*>(q); });
  return py::array_t<float>({py::ssize_t(p->size())}, p->data(), keep);
}

void bind_dr(py::module_& m);
void bind_model(py::module_& m);
void bind_metrics(py::module_& m);

}  // namespace mgpy
