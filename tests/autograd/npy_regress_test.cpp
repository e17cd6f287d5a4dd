// Regressions found by fuzzing the .npy reader (tests/fuzz/fuzz_npy.cpp), each input embedded.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <limits>
#include <string>
#include <unistd.h>

#include "autograd/base/error.hpp"
#include "autograd/base/npy.hpp"

namespace {

std::string from_hex(const std::string& hex) {
  std::string out;
  for (size_t i = 0; i + 1 < hex.size(); i += 2) out += char(std::stoi(hex.substr(i, 2), nullptr, 16));
  return out;
}

struct TmpFile {
  std::string path;
  TmpFile(const std::string& name, const std::string& bytes)
      : path("/tmp/meshgrad-npy-regress-" + std::to_string(::getpid()) + "-" + name) {
    std::ofstream(path, std::ios::binary) << bytes;
  }
  ~TmpFile() { std::remove(path.c_str()); }
};

template <typename T>
std::string error_of(const std::string& path) {
  try {
    mg::read_npy<T>(path);
  } catch (const mg::Error& e) { return e.what(); }
  return "";
}

std::string f8_file(const double* v, int n) {
  std::string h = "{'descr': '<f8', 'fortran_order': False, 'shape': (" + std::to_string(n) + ",), }";
  h.append((64 - (10 + h.size() + 1) % 64) % 64, ' ');
  h += '\n';
  return std::string("\x93NUMPY\x01\x00", 8) + char(h.size()) + char(0) + h +
         std::string(reinterpret_cast<const char*>(v), size_t(n) * 8);
}

}  // namespace

// fuzz_npy crash-c6fc3b2d: a '<f8' array holding -1.28e294, read as int64: static_cast of an
// out-of-range double is undefined behaviour (UBSan: "outside the range of representable values").
TEST_CASE("autograd: npy regression: an out-of-range float read as an integer is an error, not UB") {
  TmpFile f("crash-c6fc3b2d.npy",
            from_hex("934e554d5059010076007b276465736372273a20273c6638272c2027666f727472616e5f6f72646572273a2046616c73"
                     "652c20277368617065273a2028332c292c207d2020202020202020202020202020202020202020202020202020202020"
                     "202020202020202020202020202020202020202020200020202020202020200a000000000020f03f00000100fffffffc"
                     "0000000000000840"));
  const std::string err = error_of<int64_t>(f.path);
  CHECK(err.find(f.path) != std::string::npos);
  CHECK(err.find("element 1 (stored as '<f8') is NaN, infinite or out of range for the requested '<i8'") !=
        std::string::npos);
  // The same file read as double is fine: the value is a valid float64.
  CHECK(mg::read_npy<double>(f.path).data.size() == 3);
}

TEST_CASE("autograd: npy regression: NaN, infinity and 2^63 are refused as integers, in-range values convert") {
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  for (double bad : {nan, inf, -inf, 9223372036854775808.0, 4294967296.0 * 1e10}) {
    const double v[3] = {1.0, 2.5, bad};
    TmpFile f("bad.npy", f8_file(v, 3));
    CAPTURE(bad);
    CHECK(error_of<int64_t>(f.path).find("element 2") != std::string::npos);
  }
  const double v[3] = {-9223372036854775808.0, 2.9, -2.9};
  TmpFile f("edge.npy", f8_file(v, 3));
  auto a = mg::read_npy<int64_t>(f.path);
  CHECK(a.data[0] == std::numeric_limits<int64_t>::min());
  CHECK(a.data[1] == 2);  // truncation, as documented
  CHECK(a.data[2] == -2);
  // int32: 2^31 does not fit, -2^31 does.
  CHECK(error_of<int32_t>(f.path).find("element 0") != std::string::npos);
  const double w[2] = {-2147483648.0, 2147483648.0};
  TmpFile g("i32.npy", f8_file(w, 2));
  CHECK(error_of<int32_t>(g.path).find("element 1") != std::string::npos);
}
