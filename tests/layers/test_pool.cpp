// Mesh pooling (layers/pool.hpp): gradient check, the dense reference, bit-identity across threads
// and across the serial threshold, non-square down / up matrices, and shape errors.
#include <doctest/doctest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <random>

#include "autograd/autograd.hpp"
#include "autograd/gradcheck.hpp"
#include "graph_fixture.hpp"
#include "layers/pool.hpp"
#include "tests/layers/cheb_reference.hpp"

using namespace mg;

namespace {

// A random rows x cols matrix with 0..max_per_row non-zeros per row (some rows empty, some columns
// never used), values in [-1, 1).
Csr<double> pool_random_matrix(int64_t rows, int64_t cols, int max_per_row, uint32_t seed) {
  std::mt19937 gen(seed);
  std::vector<Csr<double>::Entry> es;
  for (int64_t r = 0; r < rows; ++r) {
    const int n = int(gen() % uint32_t(max_per_row + 1));
    for (int k = 0; k < n; ++k)
      es.push_back({r, int32_t(gen() % uint32_t(cols)), double(gen()) / 4294967296.0 * 2.0 - 1.0});
  }
  return Csr<double>::from_entries(rows, cols, std::move(es));
}

template <typename T>
std::shared_ptr<const nn::PoolMatrix<T>> pool_matrix_of(const Csr<double>& M) {
  return std::make_shared<const nn::PoolMatrix<T>>(M.cast<T>());
}

// y_b = M x_b by a dense Eigen product in double; x, y are [B][V][F].
template <typename T>
std::vector<double> pool_dense_product(const Eigen::MatrixXd& M, const std::vector<T>& x, int64_t B, int64_t F) {
  const int64_t R = M.rows(), C = M.cols();
  std::vector<double> y(size_t(B * R * F));
  using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  for (int64_t b = 0; b < B; ++b) {
    RowMat xb(C, F);
    for (int64_t i = 0; i < C * F; ++i) xb.data()[i] = double(x[size_t(b * C * F + i)]);
    Eigen::Map<RowMat>(y.data() + b * R * F, R, F) = M * xb;
  }
  return y;
}

double pool_max_rel_diff(const float* a, const std::vector<double>& r) {
  double m = 0;
  for (size_t i = 0; i < r.size(); ++i) m = std::max(m, std::abs(double(a[i]) - r[i]) / (1.0 + std::abs(r[i])));
  return m;
}

struct PoolRun {
  std::vector<float> y, dx;
};

// Forward, then backward of sum(y * w), with the given thread count; dx starts from `dx0` (the
// node adds into the input's grad).
PoolRun pool_run(const std::shared_ptr<const nn::PoolMatrix<float>>& M, const std::vector<float>& x,
                 const std::vector<float>& w, const std::vector<float>& dx0, int64_t B, int64_t F, int threads) {
  const int saved = omp_get_max_threads();
  omp_set_num_threads(threads);
  auto xv = ag::parameter(ag::Tensor<float>::from({B, M->cols(), F}, x));
  std::copy(dx0.begin(), dx0.end(), xv.grad().data());
  auto y = nn::pool(M, xv);
  ag::backward(ag::sum(ag::mul(y, ag::constant(ag::Tensor<float>::from({B, M->rows(), F}, w)))));
  omp_set_num_threads(saved);
  PoolRun r;
  r.y.assign(y.value().data(), y.value().data() + y.numel());
  r.dx.assign(xv.grad().data(), xv.grad().data() + xv.numel());
  return r;
}

bool pool_same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

}  // namespace

TEST_CASE("pool: gradient check in double against central differences, several B and F") {
  for (std::pair<int64_t, int64_t> size : {std::pair<int64_t, int64_t>{7, 13}, {13, 7}, {9, 9}})
    for (int64_t B : {1, 2, 3})
      for (int64_t F : {1, 3, 5}) {
        const int64_t rows = size.first, cols = size.second;
        CAPTURE(rows);
        CAPTURE(cols);
        CAPTURE(B);
        CAPTURE(F);
        auto M = pool_matrix_of<double>(pool_random_matrix(rows, cols, 4, uint32_t(rows * 100 + cols)));
        auto w = ag::Tensor<double>::from({B, rows, F}, test::random_values<double>(size_t(B * rows * F), 5));
        auto x = ag::Tensor<double>::from({B, cols, F}, test::random_values<double>(size_t(B * cols * F), 6));
        // sum(square(y) * w): a non-linear loss, so the gradient check sees dy vary with x
        auto f = [&](const std::vector<ag::Var<double>>& in) {
          return ag::sum(ag::mul(ag::square(nn::pool(M, in[0])), ag::constant(w)));
        };
        auto r = ag::gradcheck(f, {x});
        CHECK_MESSAGE(r.max_rel_error <= 1e-6, r.str());
      }
}

TEST_CASE("pool: float forward and backward match a dense Eigen product, B 1 / 3 / 16") {
  const int64_t rows = 23, cols = 57;
  Csr<double> Md = pool_random_matrix(rows, cols, 5, 17);
  auto M = pool_matrix_of<float>(Md);
  const Eigen::MatrixXd D = nn::reference::dense(M->op->cast<double>());
  for (int64_t B : {1, 3, 16})
    for (int64_t F : {3, 16, 21, 64, 67}) {  // the tail alone, one register, register + tail, 4 registers, 4 + tail
      CAPTURE(B);
      CAPTURE(F);
      auto x = test::random_values<float>(size_t(B * cols * F), 31);
      auto w = test::random_values<float>(size_t(B * rows * F), 32);
      auto dx0 = test::random_values<float>(size_t(B * cols * F), 33);
      PoolRun r = pool_run(M, x, w, dx0, B, F, 2);
      CHECK(pool_max_rel_diff(r.y.data(), pool_dense_product(D, x, B, F)) < 1e-6);
      std::vector<double> dx = pool_dense_product(Eigen::MatrixXd(D.transpose()), w, B, F);
      for (size_t i = 0; i < dx.size(); ++i) dx[i] += double(dx0[i]);
      CHECK(pool_max_rel_diff(r.dx.data(), dx) < 1e-6);
    }
}

TEST_CASE("pool: bit-identical for 1 and 2 threads, repeated runs, and both sides of the serial threshold") {
  // (B, rows, cols, F): 40 output values (serial) and 16 * 301 * 16 = 77 056 (threaded).
  struct Size {
    int64_t B, rows, cols, F;
  };
  for (Size s : {Size{1, 10, 40, 4}, Size{16, 301, 1200, 16}, Size{5, 1200, 301, 3}}) {
    CAPTURE(s.B);
    CAPTURE(s.rows);
    CAPTURE(s.F);
    auto M = pool_matrix_of<float>(pool_random_matrix(s.rows, s.cols, 6, 41));
    auto x = test::random_values<float>(size_t(s.B * s.cols * s.F), 42);
    auto w = test::random_values<float>(size_t(s.B * s.rows * s.F), 43);
    auto dx0 = test::random_values<float>(size_t(s.B * s.cols * s.F), 44);
    PoolRun one = pool_run(M, x, w, dx0, s.B, s.F, 1), again = pool_run(M, x, w, dx0, s.B, s.F, 1);
    PoolRun two = pool_run(M, x, w, dx0, s.B, s.F, 2), two_again = pool_run(M, x, w, dx0, s.B, s.F, 2);
    CHECK(pool_same_bits(one.y, again.y));
    CHECK(pool_same_bits(one.dx, again.dx));
    CHECK(pool_same_bits(one.y, two.y));
    CHECK(pool_same_bits(one.dx, two.dx));
    CHECK(pool_same_bits(two.y, two_again.y));
    CHECK(pool_same_bits(two.dx, two_again.dx));
    // The same problem forced through the other path (serial threshold raised, or lowered to 1).
    nn::detail::set_pool_parallel_min(s.B * s.rows * s.F >= nn::kPoolParallelMin ? int64_t(1) << 40 : 1);
    PoolRun other = pool_run(M, x, w, dx0, s.B, s.F, 2);
    nn::detail::set_pool_parallel_min(0);
    CHECK(pool_same_bits(one.y, other.y));
    CHECK(pool_same_bits(one.dx, other.dx));
    const Eigen::MatrixXd D = nn::reference::dense(M->op->cast<double>());
    CHECK(pool_max_rel_diff(two.y.data(), pool_dense_product(D, x, s.B, s.F)) < 1e-6);
  }
}

TEST_CASE("pool: non-square matrices, down 40 -> 10 and up 10 -> 40, through the module") {
  // Down: coarse vertex r keeps fine vertex 4r (COMA's D picks the vertices decimation kept). Up:
  // fine vertex v interpolates coarse vertices v/4 and v/4 + 1 (clamped), barycentric weights.
  std::vector<Csr<double>::Entry> down, up;
  for (int64_t r = 0; r < 10; ++r) down.push_back({r, int32_t(4 * r), 1.0});
  for (int64_t v = 0; v < 40; ++v) {
    const int32_t a = int32_t(v / 4), b = int32_t(std::min<int64_t>(9, v / 4 + 1));
    const double t = double(v % 4) / 4.0;
    up.push_back({v, a, 1.0 - t});
    if (b != a) up.push_back({v, b, t});
  }
  nn::Pool<double> D(pool_matrix_of<double>(Csr<double>::from_entries(10, 40, down)));
  nn::Pool<double> U(pool_matrix_of<double>(Csr<double>::from_entries(40, 10, up)));
  CHECK(D.rows() == 10);
  CHECK(D.cols() == 40);
  CHECK(U.rows() == 40);
  CHECK(U.cols() == 10);
  const int64_t B = 3, F = 2;
  auto x = ag::Tensor<double>::from({B, 40, F}, test::random_values<double>(size_t(B * 40 * F), 51));
  auto xv = ag::parameter(x.clone());
  auto coarse = D(xv);
  REQUIRE(coarse.shape() == ag::Shape{B, 10, F});
  for (int64_t b = 0; b < B; ++b)
    for (int64_t r = 0; r < 10; ++r)
      for (int64_t f = 0; f < F; ++f) CHECK(coarse.value()[(b * 10 + r) * F + f] == x[(b * 40 + 4 * r) * F + f]);
  auto fine = U(coarse);
  REQUIRE(fine.shape() == ag::Shape{B, 40, F});
  CHECK(fine.value()[(1 * 40 + 6) * F + 1] ==
        doctest::Approx(0.5 * x[(1 * 40 + 4) * F + 1] + 0.5 * x[(1 * 40 + 8) * F + 1]).epsilon(1e-15));
  // Backward through both: d sum(U D x) / dx = D^T U^T 1, i.e. at fine vertex 4r the column sum of U's column r.
  ag::backward(ag::sum(fine));
  std::vector<double> colsum(10, 0.0);
  for (auto& e : up) colsum[size_t(e.col)] += e.val;
  for (int64_t v = 0; v < 40; ++v)
    CHECK(xv.grad()[(2 * 40 + v) * F] == doctest::Approx(v % 4 == 0 ? colsum[size_t(v / 4)] : 0.0).epsilon(1e-15));
  auto r = ag::gradcheck([&](const std::vector<ag::Var<double>>& in) { return ag::sum(ag::square(U(D(in[0])))); }, {x});
  CHECK_MESSAGE(r.max_rel_error <= 1e-6, r.str());
}

TEST_CASE("pool: shape mismatches and bad matrices are clear errors") {
  auto M = pool_matrix_of<float>(pool_random_matrix(10, 40, 3, 61));
  auto bad_v = ag::parameter(ag::Tensor<float>({2, 39, 4}));
  CHECK_THROWS_WITH_AS(nn::pool(M, bad_v),
                       "pool: input shape [2, 39, 4] does not fit the pooling matrix of shape [10, 40] (expected [B, "
                       "40, F])",
                       Error);
  CHECK_THROWS_WITH_AS(nn::pool(M, ag::parameter(ag::Tensor<float>({40, 4}))),
                       doctest::Contains("input shape [40, 4] does not fit the pooling matrix of shape [10, 40]"),
                       Error);
  nn::Pool<float> layer(M);
  CHECK_THROWS_WITH_AS(layer(ag::parameter(ag::Tensor<float>({1, 10, 4}))), doctest::Contains("[1, 10, 4]"), Error);
  CHECK_THROWS_AS(nn::pool(std::shared_ptr<const nn::PoolMatrix<float>>(), bad_v), Error);
  CHECK_THROWS_AS(nn::Pool<float>(nullptr), Error);
  Csr<float> broken;
  broken.rows = 2;
  broken.cols = 3;
  broken.row_ptr = {0, 1, 2};
  broken.col = {0, 7};
  broken.val = {1.f, 1.f};
  CHECK_THROWS_WITH_AS(nn::PoolMatrix<float>{broken}, "PoolMatrix: column 7 out of range at row 1", Error);
  // An empty batch and zero features are fine (under NoGrad: nothing is left on the tape).
  ag::NoGrad no_grad;
  CHECK(nn::pool(M, ag::parameter(ag::Tensor<float>({0, 40, 4}))).shape() == ag::Shape{0, 10, 4});
  CHECK(nn::pool(M, ag::parameter(ag::Tensor<float>({2, 40, 0}))).shape() == ag::Shape{2, 10, 0});
}
