// The register-blocked Chebyshev kernels (F a multiple of one vector register: 64 bytes with AVX-512,
// 32 with AVX2) against the plain
// row loop they replace: same sums in the same CSR order, same emit arithmetic, so the bits agree.
#include <doctest/doctest.h>
#include <omp.h>

#include <cstring>
#include <string>
#include <vector>

#include "graph_fixture.hpp"
#include "layers/cheb_kernels.hpp"

using namespace mg;

namespace {

template <typename T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0;
}

// Every kernel entry point on one input, through the plain path or the dispatched (blocked) one:
// Tcat forward + backward (steps with and without prev / lower2) and the interleaved Clenshaw (steps
// with add and sub, add only, out over add) + transposed recurrence.
template <typename T>
std::vector<std::vector<T>> run_all(const nn::ChebGraph<T>& g, int64_t B, int64_t K, int64_t F, bool plain) {
  const int64_t V = g.vertices();
  nn::detail::set_cheb_plain_kernels(plain);
  std::vector<T> tcat = test::random_values<T>(size_t(V * B * K * F), 51);
  std::vector<T> gt = test::random_values<T>(size_t(V * B * K * F), 52);
  std::vector<T> u = test::random_values<T>(size_t(K * B * V * F), 53);
  std::vector<T> g0 = test::random_values<T>(size_t(B * V * F), 54);
  std::vector<T> gs(size_t(K * B * V * F));
  nn::cheb_forward(g, tcat.data(), B, K, F);
  nn::cheb_backward(g, gt.data(), B, K, F);
  nn::cheb_clenshaw(g, u.data(), B, K, F);
  nn::cheb_transposed_interleaved(g, g0.data(), gs.data(), B, K, F);
  nn::detail::set_cheb_plain_kernels(false);
  return {tcat, gt, u, gs};
}

template <typename T>
void check_widths(const nn::ChebGraph<T>& g, std::initializer_list<int64_t> widths) {
  for (int threads : {1, 2})
    for (int64_t F : widths)
      for (int64_t B : {1, 3})
        for (int64_t K : {2, 4}) {
          CAPTURE(threads);
          CAPTURE(F);
          CAPTURE(B);
          CAPTURE(K);
          const int saved = omp_get_max_threads();
          omp_set_num_threads(threads);
          auto plain = run_all(g, B, K, F, true);
          auto fast = run_all(g, B, K, F, false);
          omp_set_num_threads(saved);
          const std::string what[] = {"tcat forward", "tcat backward", "clenshaw slots", "clenshaw y",
                                      "transposed interleaved"};
          for (size_t i = 0; i < plain.size(); ++i) {
            CAPTURE(what[i]);
            CHECK(same_bits(plain[i], fast[i]));
          }
        }
}

}  // namespace

TEST_CASE("cheb kernels: the register-blocked kernels agree bit for bit with the plain reference kernels") {
  // 301 vertices: at F >= 64 the threaded path runs too (V*B*F >= kChebParallelMin).
  Csr<double> L = test::small_mesh_graph(301, 200, 13);
  // Widths that are blocked by 8, 4, 2 and 1 registers of either size, the fixed narrow widths 1, 3,
  // 9, 18 and the plain fallback (float F = 20, 72 with AVX-512; double F = 10).
  SUBCASE("float: every register blocking, the narrow widths and the plain fallback") {
    nn::ChebGraph<float> g(L.cast<float>());
    check_widths(g, {8, 16, 24, 32, 48, 64, 128, 256, 72, 20, 1, 3, 9, 18});
  }
  SUBCASE("double: every register blocking, the narrow widths and the plain fallback") {
    nn::ChebGraph<double> g(L);
    check_widths(g, {4, 8, 12, 64, 72, 128, 10, 1, 3, 9, 18});
  }
  SUBCASE("a non-symmetric operator (the transposed recurrence reads L^T)") {
    Csr<double> Ln = L;
    for (int64_t r = 0; r < Ln.rows; ++r)
      for (int64_t k = Ln.row_ptr[size_t(r)]; k < Ln.row_ptr[size_t(r + 1)]; ++k)
        Ln.val[size_t(k)] *= 1.0 + 0.03 * double(r % 7);
    nn::ChebGraph<float> g(Ln.cast<float>());
    REQUIRE_FALSE(g.symmetric);
    check_widths(g, {64, 128});
  }
}
