// Our FP32 GEMM kernel (autograd/gemm_kernels.hpp) against a plain double triple loop: each
// micro-kernel the CPU runs, every operand layout, partial tiles in both directions, inner
// dimensions past one block, overwrite and accumulate, and nothing written outside C.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "autograd/gemm_kernels.hpp"
#include "autograd/rng.hpp"

using namespace mg::ag;

namespace {

struct Operand {
  std::vector<float> v;
  int64_t rs, cs;  // element (i, j) at v[i * rs + j * cs]
  float at(int64_t i, int64_t j) const { return v[size_t(i * rs + j * cs)]; }
};

// rows x cols in one of four layouts: 0 row-major, 1 column-major, 2 row-major with a padded
// leading dimension, 3 neither stride 1 (every other element of a wider row-major block).
Operand make(int64_t rows, int64_t cols, int layout, Rng& rng) {
  Operand o;
  int64_t size = 0;
  if (layout == 0) o.rs = cols, o.cs = 1, size = rows * cols;
  if (layout == 1) o.rs = 1, o.cs = rows, size = rows * cols;
  if (layout == 2) o.rs = cols + 5, o.cs = 1, size = rows * (cols + 5);
  if (layout == 3) o.rs = 2 * cols + 1, o.cs = 2, size = rows * (2 * cols + 1);
  o.v.resize(size_t(size));
  for (float& x : o.v) x = float(rng.uniform(-1.0, 1.0));
  return o;
}

// Runs one product and checks it against the double reference, element by element, within the
// forward error bound of a length-k sum of float products (plus the added C).
void check_product(int64_t m, int64_t n, int64_t k, int la, int lb, bool accumulate, Rng& rng) {
  const Operand A = make(m, k, la, rng), B = make(k, n, lb, rng);
  const int64_t ldc = n + 3;
  const float guard = -1234.5f;
  std::vector<float> C(size_t(m * ldc), guard), C0(size_t(m * ldc));
  for (int64_t i = 0; i < m; ++i)
    for (int64_t j = 0; j < n; ++j)
      C[size_t(i * ldc + j)] = accumulate ? float(rng.uniform(-1.0, 1.0)) : std::numeric_limits<float>::quiet_NaN();
  C0 = C;
  REQUIRE(detail::packed_sgemm(m, n, k, A.v.data(), A.rs, A.cs, B.v.data(), B.rs, B.cs, C.data(), ldc, accumulate));
  const double eps = std::numeric_limits<float>::epsilon();
  int64_t bad = 0, guards = 0;
  for (int64_t i = 0; i < m; ++i) {
    for (int64_t j = 0; j < n; ++j) {
      double ref = accumulate ? double(C0[size_t(i * ldc + j)]) : 0.0, mag = std::abs(ref);
      for (int64_t p = 0; p < k; ++p) {
        ref += double(A.at(i, p)) * double(B.at(p, j));
        mag += std::abs(double(A.at(i, p)) * double(B.at(p, j)));
      }
      if (!(std::abs(double(C[size_t(i * ldc + j)]) - ref) <= 2.0 * eps * double(k + 2) * mag + 1e-30)) ++bad;
    }
    for (int64_t j = n; j < ldc; ++j) guards += C[size_t(i * ldc + j)] != guard;
  }
  INFO("m " << m << " n " << n << " k " << k << " layouts " << la << "/" << lb << " accumulate " << accumulate);
  CHECK(bad == 0);
  CHECK(guards == 0);
}

std::vector<std::string> kernels() {
  std::vector<std::string> out;
  for (const char* name : {"avx512", "avx2"})
    if (detail::use_packed_sgemm_isa(name)) out.push_back(name);
  detail::use_packed_sgemm_isa("");
  return out;
}

}  // namespace

TEST_CASE("gemm kernel: every micro-kernel agrees with a double product on every layout and partial tile") {
  const std::vector<std::string> names = kernels();
  if (names.empty()) {
    MESSAGE("this CPU has neither AVX-512 nor AVX2 + FMA: ag::gemm uses BLAS / Eigen only");
    CHECK(std::string(detail::packed_sgemm_isa()).empty());
    return;
  }
  Rng rng(7);
  for (const std::string& name : names) {
    REQUIRE(detail::use_packed_sgemm_isa(name.c_str()));
    CAPTURE(name);
    CHECK(std::string(detail::packed_sgemm_isa()) == name);
    for (int64_t m : {1, 5, 12, 13, 50})
      for (int64_t n : {1, 15, 16, 33, 70})
        for (int64_t k : {1, 7, 40}) check_product(m, n, k, int((m + n + k) % 4), int((m * n + k) % 4), (m + k) % 2 == 0, rng);
    for (int la = 0; la < 4; ++la)
      for (int lb = 0; lb < 4; ++lb) {
        check_product(29, 37, 64, la, lb, false, rng);
        check_product(29, 37, 64, la, lb, true, rng);
      }
    // Past one inner block (1024): a few rows (packed panels) and many rows (read in place).
    check_product(20, 40, 1100, 1, 0, false, rng);  // few rows, wider than tall: computed as C^T
    check_product(100, 40, 1100, 1, 2, true, rng);   // few rows, taller than wide: packed panels
    check_product(300, 40, 1100, 0, 0, true, rng);
    check_product(13, 1100, 1100, 1, 0, true, rng);  // B wider than one 1.5 MB block: two column blocks
  }
  detail::use_packed_sgemm_isa("");
}

TEST_CASE("gemm kernel: a row's result does not depend on the other rows computed with it, nor on the run") {
  // ag::gemm gives each thread a slab of rows; the same bits for a row whichever slab it is in is
  // what makes a product the same for every split of the rows.
  if (kernels().empty()) return;
  Rng rng(11);
  const int64_t m = 100, n = 70, k = 1100;
  const Operand A = make(m, k, 0, rng), B = make(k, n, 0, rng);
  std::vector<float> all(size_t(m * n)), again(size_t(m * n)), part(size_t(m * n));
  REQUIRE(detail::packed_sgemm(m, n, k, A.v.data(), A.rs, 1, B.v.data(), B.rs, 1, all.data(), n, false));
  REQUIRE(detail::packed_sgemm(m, n, k, A.v.data(), A.rs, 1, B.v.data(), B.rs, 1, again.data(), n, false));
  for (int64_t s : {0, 37, 49})  // slabs [0, 37), [37, 49), [49, 100)
    REQUIRE(detail::packed_sgemm((s == 0 ? 37 : s == 37 ? 12 : 51), n, k, A.v.data() + s * A.rs, A.rs, 1,
                                 B.v.data(), B.rs, 1, part.data() + s * n, n, false));
  CHECK(all == again);
  CHECK(all == part);
}

TEST_CASE("gemm kernel: an unknown kernel name is refused and changes nothing") {
  const std::string before = detail::packed_sgemm_isa();
  CHECK_FALSE(detail::use_packed_sgemm_isa("sse9"));
  CHECK(std::string(detail::packed_sgemm_isa()) == before);
}
