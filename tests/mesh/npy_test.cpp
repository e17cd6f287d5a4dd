// .npy reader/writer (autograd/base/npy.hpp): round trips, the embedded ICT files, and every rejection.
#include <doctest/doctest.h>

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <string>
#include <unistd.h>

#include "autograd/base/error.hpp"
#include "autograd/base/npy.hpp"

namespace {

std::string tmp_path(const std::string& name) {
  return "/tmp/meshgrad-test-npy-" + std::to_string(::getpid()) + "-" + name;
}

void write_raw(const std::string& path, const std::string& bytes) { std::ofstream(path, std::ios::binary) << bytes; }

// A hand-made .npy: preamble of version `major`, header text, then `data` bytes.
std::string npy_bytes(const std::string& header, const std::string& data, int major = 1) {
  std::string out = std::string("\x93NUMPY", 6) + char(major) + char(0);
  std::string h = header + "\n";
  if (major == 1) {
    out += char(h.size() & 0xff);
    out += char(h.size() >> 8);
  } else {
    for (int i = 0; i < 4; ++i) out += char((h.size() >> (8 * i)) & 0xff);
  }
  return out + h + data;
}

std::string error_of(const std::string& path) {
  try {
    mg::read_npy<double>(path);
  } catch (const mg::Error& e) { return e.what(); }
  return "";
}

}  // namespace

TEST_CASE("npy: write then read round-trips float64 and float32, with conversion") {
  std::string p = tmp_path("rt.npy");
  std::vector<double> v = {1.5, -2.25, 3e-300, 4, 5, 6};
  mg::write_npy(p, {2, 3}, v.data());
  auto a = mg::read_npy<double>(p);
  CHECK(a.shape == std::vector<int64_t>{2, 3});
  CHECK(a.data == v);
  auto f = mg::read_npy<float>(p);
  CHECK(f.data[1] == -2.25f);
  // The data starts on a 64-byte boundary, as NumPy writes it.
  std::ifstream in(p, std::ios::binary | std::ios::ate);
  CHECK(int64_t(in.tellg()) % 64 == int64_t(6 * sizeof(double)) % 64);

  std::vector<float> w = {0.5f, 7.f, -1.f};
  mg::write_npy(p, {3}, w.data());
  auto b = mg::read_npy<double>(p, {-1});
  CHECK(b.shape == std::vector<int64_t>{3});
  CHECK(b.data[0] == 0.5);
  CHECK(b.data[2] == -1.0);
  CHECK_THROWS_WITH_AS(mg::read_npy<double>(p, {3, 1}), doctest::Contains("shape (3,) but expected (3, 1)"), mg::Error);
  std::remove(p.c_str());
}

TEST_CASE("npy: format 2.0 and int dtypes are read") {
  std::string p = tmp_path("v2.npy");
  int32_t ints[3] = {7, -8, 9};
  write_raw(p, npy_bytes("{'descr': '<i4', 'fortran_order': False, 'shape': (3,), }",
                         std::string(reinterpret_cast<char*>(ints), 12), 2));
  auto a = mg::read_npy<double>(p);
  CHECK(a.shape == std::vector<int64_t>{3});
  CHECK(a.data == std::vector<double>{7, -8, 9});
  int64_t big[2] = {int64_t(1) << 40, -3};
  write_raw(p, npy_bytes("{'descr': '<i8', 'fortran_order': False, 'shape': (1, 2), }",
                         std::string(reinterpret_cast<char*>(big), 16)));
  auto b = mg::read_npy<int64_t>(p);
  CHECK(b.data[0] == (int64_t(1) << 40));
  CHECK(b.data[1] == -3);
  std::remove(p.c_str());
}

TEST_CASE("npy: the embedded ICT expression file") {
  auto e = mg::read_npy<float>(MESHGRAD_SOURCE_DIR "/data/ict-face/expression.npy");
  CHECK(e.shape == std::vector<int64_t>{53, 9409, 3});
  CHECK(int64_t(e.data.size()) == 53 * 9409 * 3);
}

TEST_CASE("npy: malformed files are refused with the file name and the defect") {
  std::string p = tmp_path("bad.npy");
  std::string eight(8, '\0');
  const char* ok_hdr = "{'descr': '<f8', 'fortran_order': False, 'shape': (1,), }";

  write_raw(p, "PK\x03\x04 this is a zip");
  CHECK(error_of(p).find(p + ": not a .npy file (bad magic") != std::string::npos);
  write_raw(p, npy_bytes("{'descr': '>f8', 'fortran_order': False, 'shape': (1,), }", eight));
  CHECK(error_of(p).find("big-endian dtype '>f8'") != std::string::npos);
  write_raw(p, npy_bytes("{'descr': '<f8', 'fortran_order': True, 'shape': (1,), }", eight));
  CHECK(error_of(p).find("fortran_order True") != std::string::npos);
  write_raw(p, npy_bytes("{'descr': '<c16', 'fortran_order': False, 'shape': (1,), }", eight));
  CHECK(error_of(p).find("unsupported dtype '<c16'") != std::string::npos);
  write_raw(p, npy_bytes(ok_hdr, std::string(5, '\0')));
  CHECK(error_of(p).find("truncated data: shape (1,)") != std::string::npos);
  write_raw(p, npy_bytes(ok_hdr, std::string(16, '\0')));
  CHECK(error_of(p).find("8 bytes after the data") != std::string::npos);
  write_raw(p, npy_bytes("{'descr': '<f8', 'fortran_order': False, 'shape': (100000000000, 100000000), }", eight));
  CHECK(error_of(p).find("absurdly large") != std::string::npos);
  write_raw(p, npy_bytes("{'descr': '<f8', 'fortran_order': False, 'shape': (4000000000,), }", eight));
  CHECK(error_of(p).find("truncated data") != std::string::npos);  // refused from the file size, not by allocating
  write_raw(p, npy_bytes("{'descr': '<f8', 'fortran_order': False}", eight));
  CHECK(error_of(p).find("no 'shape' entry") != std::string::npos);
  write_raw(p, std::string("\x93NUMPY\x01\x00\xff\x00{'descr'", 17));
  CHECK(error_of(p).find("truncated .npy header") != std::string::npos);
  std::remove(p.c_str());
  CHECK(error_of(p).find(p + ": cannot open") != std::string::npos);
}
