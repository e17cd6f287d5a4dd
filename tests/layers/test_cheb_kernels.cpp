// The Chebyshev CSR kernels against the dense reference, and their determinism across runs and threads.
#include <doctest/doctest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "graph_fixture.hpp"
#include "layers/cheb_kernels.hpp"
#include "tests/layers/cheb_reference.hpp"

using namespace mg;

namespace {

// max |a - r| / (1 + |r|) over all elements.
double max_rel_diff(const std::vector<float>& a, const std::vector<double>& r) {
  REQUIRE(a.size() == r.size());
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(double(a[i]) - r[i]) / (1.0 + std::abs(r[i])));
  return m;
}

struct KernelRun {
  std::vector<float> tcat, dx;
};

// Forward from x, then backward from g, with the given thread count.
KernelRun run_kernels(const nn::ChebGraph<float>& g, const std::vector<float>& x, const std::vector<float>& grad,
                      int64_t B, int64_t K, int64_t F, int threads) {
  const int64_t V = g.vertices();
  int saved = omp_get_max_threads();
  omp_set_num_threads(threads);
  KernelRun r;
  r.tcat.assign(size_t(V * B * K * F), 0.f);
  nn::cheb_pack(x.data(), r.tcat.data(), B, V, K, F);
  nn::cheb_forward(g, r.tcat.data(), B, K, F);
  std::vector<float> gt = grad;
  nn::cheb_backward(g, gt.data(), B, K, F);
  r.dx.assign(size_t(B * V * F), NAN);  // stored, not added: what dx held is ignored
  nn::cheb_unpack_add(gt.data(), r.dx.data(), B, V, K, F, false);
  omp_set_num_threads(saved);
  return r;
}

bool bit_identical(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

}  // namespace

TEST_CASE("cheb kernels: forward and backward match the dense reference, batch 1/2/5, 1 and 2 threads") {
  Csr<float> L = test::small_mesh_graph(37, 25, 7).cast<float>();
  nn::ChebGraph<float> g(L);
  CHECK(g.symmetric);
  const int64_t V = 37, F = 5;
  for (int64_t K : {1, 2, 3, 4})
    for (int64_t B : {1, 2, 5})
      for (int threads : {1, 2}) {
        CAPTURE(K);
        CAPTURE(B);
        CAPTURE(threads);
        auto x = test::random_values<float>(size_t(B * V * F), 11);
        auto grad = test::random_values<float>(size_t(V * B * K * F), 12);
        KernelRun r = run_kernels(g, x, grad, B, K, F, threads);
        CHECK(max_rel_diff(r.tcat, nn::reference::forward(L, x, B, K, F)) < 2e-6 * double(K));
        CHECK(max_rel_diff(r.dx, nn::reference::backward(L, grad, B, K, F)) < 2e-6 * double(K));
      }
}

TEST_CASE("cheb kernels: bit-identical across repeated runs and across 1 vs 2 threads") {
  Csr<float> L = test::small_mesh_graph(301, 200, 3).cast<float>();
  nn::ChebGraph<float> g(L);
  const int64_t V = 301, F = 64, K = 3;
  static_assert(301 * 64 >= nn::kChebParallelMin, "the threaded path must run");
  for (int64_t B : {1, 2, 5}) {
    CAPTURE(B);
    auto x = test::random_values<float>(size_t(B * V * F), 21);
    auto grad = test::random_values<float>(size_t(V * B * K * F), 22);
    KernelRun one = run_kernels(g, x, grad, B, K, F, 1);
    KernelRun again = run_kernels(g, x, grad, B, K, F, 1);
    KernelRun two = run_kernels(g, x, grad, B, K, F, 2);
    KernelRun two_again = run_kernels(g, x, grad, B, K, F, 2);
    CHECK(bit_identical(one.tcat, again.tcat));
    CHECK(bit_identical(one.dx, again.dx));
    CHECK(bit_identical(one.tcat, two.tcat));
    CHECK(bit_identical(one.dx, two.dx));
    CHECK(max_rel_diff(two.tcat, nn::reference::forward(L, x, B, K, F)) < 1e-5);
    CHECK(max_rel_diff(two.dx, nn::reference::backward(L, grad, B, K, F)) < 1e-5);
    CHECK(bit_identical(two.tcat, two_again.tcat));
    CHECK(bit_identical(two.dx, two_again.dx));
  }
}

TEST_CASE("cheb kernels: a batch split into chunks gives each mesh exactly its single-mesh result") {
  Csr<float> L = test::small_mesh_graph(61, 40, 5).cast<float>();
  nn::ChebGraph<float> g(L);
  // F a little under half the chunk width, not a multiple of a vector register (the plain path)
  const int64_t V = 61, F = nn::kChebChunkValues / 2 - 4, K = 3, B = 5;
  REQUIRE(nn::cheb_chunk(B, F) == 2);  // chunks of 2, 2, 1 meshes
  CHECK(nn::cheb_chunk(16, 8) == 16);
  CHECK(nn::cheb_chunk(3, 4096) == 1);
  auto x = test::random_values<float>(size_t(B * V * F), 31);
  auto grad = test::random_values<float>(size_t(V * B * K * F), 32);
  for (int threads : {1, 2}) {
    CAPTURE(threads);
    KernelRun all = run_kernels(g, x, grad, B, K, F, threads);
    CHECK(max_rel_diff(all.tcat, nn::reference::forward(L, x, B, K, F)) < 1e-5);
    CHECK(max_rel_diff(all.dx, nn::reference::backward(L, grad, B, K, F)) < 1e-5);
    for (int64_t b = 0; b < B; ++b) {
      CAPTURE(b);
      std::vector<float> xb(x.begin() + b * V * F, x.begin() + (b + 1) * V * F);
      std::vector<float> gb(size_t(V * K * F));
      for (int64_t v = 0; v < V; ++v) std::copy_n(grad.begin() + (v * B + b) * K * F, K * F, gb.begin() + v * K * F);
      KernelRun one = run_kernels(g, xb, gb, 1, K, F, threads);
      bool same_t = true, same_dx = true;
      for (int64_t v = 0; v < V; ++v)
        same_t = same_t && std::memcmp(one.tcat.data() + v * K * F, all.tcat.data() + (v * B + b) * K * F,
                                       size_t(K * F) * sizeof(float)) == 0;
      same_dx = std::memcmp(one.dx.data(), all.dx.data() + b * V * F, size_t(V * F) * sizeof(float)) == 0;
      CHECK(same_t);
      CHECK(same_dx);
    }
  }
}

TEST_CASE("cheb kernels: a non-symmetric operator uses its explicit transpose in the backward") {
  Csr<double> L = test::small_mesh_graph(23, 10, 5);
  // Make it non-symmetric by scaling each row differently (a random-walk-like operator).
  for (int64_t r = 0; r < L.rows; ++r)
    for (int64_t k = L.row_ptr[size_t(r)]; k < L.row_ptr[size_t(r + 1)]; ++k)
      L.val[size_t(k)] *= 1.0 + 0.05 * double(r % 5);
  nn::ChebGraph<double> g(L);
  CHECK_FALSE(g.symmetric);
  CHECK(g.transpose.get() != g.op.get());
  const int64_t V = 23, F = 3, K = 3, B = 2;
  auto grad = test::random_values<double>(size_t(V * B * K * F), 4);
  auto gt = grad;
  nn::cheb_backward(g, gt.data(), B, K, F);
  std::vector<double> dx(size_t(B * V * F), 0.0);
  nn::cheb_unpack_add(gt.data(), dx.data(), B, V, K, F, true);
  auto ref = nn::reference::backward(L, grad, B, K, F);
  double m = 0;
  for (size_t i = 0; i < dx.size(); ++i) m = std::max(m, std::abs(dx[i] - ref[i]));
  CHECK(m < 1e-12);
}

TEST_CASE("csr: from_entries sorts, sums repeated entries in order, keeps zeros, refuses out-of-range") {
  using E = Csr<double>::Entry;
  // Unsorted, (1, 0) three times (0.1 + 0.2 + 0.3 in that order), an explicit zero at (0, 2).
  Csr<double> A =
      Csr<double>::from_entries(2, 3, {{1, 2, 5.0}, {1, 0, 0.1}, {0, 2, 0.0}, {1, 0, 0.2}, {0, 1, 4.0}, {1, 0, 0.3}});
  A.validate();
  CHECK(A.row_ptr == std::vector<int64_t>{0, 2, 4});
  CHECK(A.col == std::vector<int32_t>{1, 2, 0, 2});
  CHECK(A.val == std::vector<double>{4.0, 0.0, (0.1 + 0.2) + 0.3, 5.0});
  CHECK(A.val[2] != 0.1 + (0.2 + 0.3));  // the order of the sum is the input's
  Csr<double> B = Csr<double>::from_entries(A.rows, A.cols, A.entries());
  CHECK(B.row_ptr == A.row_ptr);
  CHECK(B.col == A.col);
  CHECK(B.val == A.val);
  Csr<double> empty = Csr<double>::from_entries(3, 3, {});
  empty.validate();
  CHECK(empty.row_ptr == std::vector<int64_t>{0, 0, 0, 0});
  CHECK_THROWS_WITH_AS(Csr<double>::from_entries(2, 3, {E{0, 3, 1.0}}, "op"),
                       doctest::Contains("op: entry (0, 3) outside 2 x 3"), mg::Error);
  CHECK_THROWS_WITH_AS(Csr<double>::from_entries(2, 3, {E{2, 0, 1.0}}), doctest::Contains("outside"), mg::Error);
}

TEST_CASE("cheb kernels: csr_transpose is exact and ChebGraph rejects a non-square operator") {
  const Csr<double> A = Csr<double>::from_entries(2, 3, {{0, 0, 1.0}, {0, 2, 2.0}, {1, 1, 3.0}});
  Csr<double> t = nn::csr_transpose(A);
  CHECK(t.rows == 3);
  CHECK(t.cols == 2);
  CHECK(t.row_ptr == std::vector<int64_t>{0, 1, 2, 3});
  CHECK(t.col == std::vector<int32_t>{0, 1, 0});
  CHECK(t.val == std::vector<double>{1.0, 3.0, 2.0});
  CHECK_THROWS_WITH_AS(nn::ChebGraph<double>{A}, doctest::Contains("must be square"), mg::Error);
}

namespace {

// Slot-major U [K][B][V][F] -> y [B][V][F] = sum_k T_k U_k, and g0 [B][V][F] -> [K-1][B][V][F] with
// slot k-1 = T_k^T g0, through the dense polynomials.
void reference_slots(const Csr<double>& L, const std::vector<double>& u, const std::vector<double>& g0, int64_t B,
                     int64_t K, int64_t F, std::vector<double>& y, std::vector<double>& gs) {
  const int64_t V = L.rows;
  auto P = nn::reference::chebyshev_polynomials(L, K);
  y.assign(size_t(B * V * F), 0.0);
  gs.assign(size_t(std::max<int64_t>(K - 1, 0) * B * V * F), 0.0);
  using M = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  for (int64_t b = 0; b < B; ++b) {
    Eigen::Map<M> yb(y.data() + b * V * F, V, F);
    Eigen::Map<const M> gb(g0.data() + b * V * F, V, F);
    for (int64_t k = 0; k < K; ++k) {
      yb += P[size_t(k)] * Eigen::Map<const M>(u.data() + (k * B + b) * V * F, V, F);
      if (k > 0) Eigen::Map<M>(gs.data() + ((k - 1) * B + b) * V * F, V, F) = P[size_t(k)].transpose() * gb;
    }
  }
}

}  // namespace

TEST_CASE("cheb kernels: Clenshaw (theta first) and its transposed recurrence match the dense reference") {
  Csr<double> L = test::small_mesh_graph(301, 200, 9);
  // A non-symmetric operator too, so that the transposed recurrence must use L^T.
  Csr<double> Ln = L;
  for (int64_t r = 0; r < Ln.rows; ++r)
    for (int64_t k = Ln.row_ptr[size_t(r)]; k < Ln.row_ptr[size_t(r + 1)]; ++k)
      Ln.val[size_t(k)] *= 1.0 + 0.03 * double(r % 7);
  const int64_t V = 301;
  for (const Csr<double>* op : {&L, &Ln}) {
    nn::ChebGraph<double> g(*op);
    for (int64_t K : {1, 2, 3, 5})
      for (int64_t F : {3, 64, 200})  // 200: chunks of 2 meshes, 64: the threaded path
        for (int64_t B : {1, 5}) {
          CAPTURE(g.symmetric);
          CAPTURE(K);
          CAPTURE(F);
          CAPTURE(B);
          auto u = test::random_values<double>(size_t(K * B * V * F), 41);
          auto g0 = test::random_values<double>(size_t(B * V * F), 42);
          std::vector<double> y_ref, gs_ref;
          reference_slots(*op, u, g0, B, K, F, y_ref, gs_ref);
          std::vector<double> first_y, first_gs;
          for (int threads : {1, 2}) {
            int saved = omp_get_max_threads();
            omp_set_num_threads(threads);
            // slot-major u -> the kernel's interleaved [B][V][K][F]; y comes back in slot 0
            std::vector<double> uu(u.size()), y(size_t(B * V * F)), gi(size_t(K * B * V * F));
            for (int64_t r = 0; r < B * V; ++r)
              for (int64_t k = 0; k < K; ++k)
                for (int64_t f = 0; f < F; ++f) uu[size_t((r * K + k) * F + f)] = u[size_t((k * B * V + r) * F + f)];
            nn::cheb_clenshaw(g, uu.data(), B, K, F);
            for (int64_t r = 0; r < B * V; ++r)
              for (int64_t f = 0; f < F; ++f) y[size_t(r * F + f)] = uu[size_t(r * K * F + f)];
            nn::cheb_transposed_interleaved(g, g0.data(), gi.data(), B, K, F);
            omp_set_num_threads(saved);
            // interleaved [B][V][K][F] -> the reference's slot-major [K-1][B][V][F]; slot 0 is g0 itself
            std::vector<double> gs(gs_ref.size());
            for (int64_t r = 0; r < B * V; ++r)
              for (int64_t f = 0; f < F; ++f) {
                CHECK(gi[size_t(r * K * F + f)] == g0[size_t(r * F + f)]);
                for (int64_t k = 1; k < K; ++k)
                  gs[size_t(((k - 1) * B * V + r) * F + f)] = gi[size_t((r * K + k) * F + f)];
              }
            double ey = 0, eg = 0;
            for (size_t i = 0; i < y.size(); ++i)
              ey = std::max(ey, std::abs(y[i] - y_ref[i]) / (1 + std::abs(y_ref[i])));
            for (size_t i = 0; i < gs.size(); ++i)
              eg = std::max(eg, std::abs(gs[i] - gs_ref[i]) / (1 + std::abs(gs_ref[i])));
            CHECK(ey < 1e-12);
            CHECK(eg < 1e-12);
            if (threads == 1) {
              first_y = y, first_gs = gs;
            } else {
              CHECK(first_y == y);  // bit-identical across thread counts
              CHECK(first_gs == gs);
            }
          }
        }
  }
}
