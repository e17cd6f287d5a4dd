#pragma once
// NumPy .npy files: the exchange format for tensors, DR fields and the embedded ICT model.
// Reads format 1.0, 2.0 and 3.0 headers; writes 1.0. Little-endian, C order only:
// '<f4', '<f8', '<i4', '<i8' (and '|' / '=' byte orders where they mean the same on x86-64).
// Every defect (bad magic, big-endian or Fortran-order data, an unknown dtype, a shape that does
// not match the file size, a size larger than this machine's memory) throws mg::Error naming the
// file and what is wrong, before any large allocation.
#include <cstdint>
#include <string>
#include <vector>

namespace mg {

template <typename T>
struct NpyArray {
  std::vector<int64_t> shape;  // e.g. {53, 9409, 3}; {} for a scalar
  std::vector<T> data;         // prod(shape) values, C (row-major) order

  int64_t size() const;  // prod(shape)
};

// Reads PATH and converts the stored values to T (T = float, double, int32_t or int64_t).
// Conversion follows static_cast (float64 -> float32 rounds; float -> int truncates); a value the
// integer T cannot hold (NaN, infinite, out of range) is an mg::Error naming the element.
template <typename T>
NpyArray<T> read_npy(const std::string& path);

// Reads PATH and checks its shape: expected[i] == -1 accepts any extent in dimension i.
// Throws "PATH: shape (2, 3) but expected (#, 9)" on a mismatch.
template <typename T>
NpyArray<T> read_npy(const std::string& path, const std::vector<int64_t>& expected);

// Writes prod(shape) values from data (C order) as format 1.0, dtype of T
// (float -> '<f4', double -> '<f8', int32_t -> '<i4', int64_t -> '<i8'), through AtomicFile.
template <typename T>
void write_npy(const std::string& path, const std::vector<int64_t>& shape, const T* data);

template <typename T>
void write_npy(const std::string& path, const NpyArray<T>& a) {
  write_npy(path, a.shape, a.data.data());
}

// "(53, 9409, 3)" — shapes in messages.
std::string shape_string(const std::vector<int64_t>& shape);

}  // namespace mg
