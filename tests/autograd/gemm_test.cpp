// ag::gemm, the engine's one dense product: its thread split against a plain triple loop, for
// the shapes this network has (thin batch rows, wide decoder outputs, transposed operands).
#include <doctest/doctest.h>
#include <omp.h>

#include <cmath>
#include <string>
#include <tuple>

#include "autograd/autograd.hpp"
#include "autograd/gemm_kernels.hpp"

using namespace mg::ag;

namespace {
using Mat = RowMatrix<float>;

Mat random_mat(int64_t r, int64_t c, uint64_t seed) {
  Rng rng(seed);
  Mat m(r, c);
  for (int64_t i = 0; i < r; ++i)
    for (int64_t j = 0; j < c; ++j) m(i, j) = float(rng.uniform(-1.0, 1.0));
  return m;
}

// max |x - y| relative to the largest reference magnitude
double rel_diff(const Mat& x, const Eigen::MatrixXd& ref) {
  return (x.cast<double>() - ref).cwiseAbs().maxCoeff() / std::max(1.0, ref.cwiseAbs().maxCoeff());
}
}  // namespace

TEST_CASE("gemm: the per-thread split agrees with a plain product for thin and wide and transposed shapes") {
  const int saved = omp_get_max_threads();
  // rows, inner, cols: a batch of 16 through wide layers, a ChebConv-like tall product, odd sizes
  for (auto [m, k, n] :
       {std::tuple<int64_t, int64_t, int64_t>{16, 2000, 300}, {16, 300, 5000}, {3001, 81, 70}, {37, 129, 1031}}) {
    const Mat a = random_mat(m, k, 1), b = random_mat(k, n, 2), g = random_mat(m, n, 3);
    const Eigen::MatrixXd ad = a.cast<double>(), bd = b.cast<double>(), gd = g.cast<double>();
    for (int threads : {1, 2}) {
      omp_set_num_threads(threads);
      Mat c(m, n);
      gemm(c, a, b, false);  // forward
      CHECK(rel_diff(c, ad * bd) < 1e-5);
      Mat da = Mat::Ones(m, k);
      gemm(da, g, b.transpose(), true);  // dA += G B^T, accumulating
      CHECK(rel_diff(da, Eigen::MatrixXd::Ones(m, k) + gd * bd.transpose()) < 1e-5);
      Mat db = Mat::Zero(k, n);
      gemm(db, a.transpose(), g, true);  // dB += A^T G
      CHECK(rel_diff(db, ad.transpose() * gd) < 1e-5);
      // a block of a larger matrix as the destination (ChebConv writes one mesh's rows)
      Mat big = Mat::Zero(2 * m, n);
      gemm(big.middleRows(m, m), a, b, false);
      CHECK(big.topRows(m).cwiseAbs().maxCoeff() == 0.0f);
      CHECK(rel_diff(big.bottomRows(m), ad * bd) < 1e-5);
    }
  }
  omp_set_num_threads(saved);
}

TEST_CASE("gemm: the same thread count gives bit-identical results on every call") {
  const Mat a = random_mat(16, 3000, 4), b = random_mat(3000, 400, 5);
  Mat c1(16, 400), c2(16, 400);
  gemm(c1, a, b, false);
  gemm(c2, a, b, false);
  CHECK((c1.array() == c2.array()).all());
}

TEST_CASE("gemm: a deep inner dimension split across threads agrees with a plain product") {
  // dTheta = x^T dU of a large batch: 40 x 24 from 70001 rows (an odd length, so the slabs are uneven).
  const int saved = omp_get_max_threads();
  const int64_t rows = 70001, fin = 40, fout = 24;
  const Mat x = random_mat(rows, fin, 6), du = random_mat(rows, fout, 7);
  const Eigen::MatrixXd ref =
      Eigen::MatrixXd::Constant(fin, fout, 0.5) + x.cast<double>().transpose() * du.cast<double>();
  for (int threads : {1, 2, 3}) {
    omp_set_num_threads(threads);
    Mat d1 = Mat::Constant(fin, fout, 0.5f), d2 = d1;
    gemm(d1, x.transpose(), du, true);
    gemm(d2, x.transpose(), du, true);
    CHECK(rel_diff(d1, ref) < 1e-5);
    CHECK((d1.array() == d2.array()).all());
    Mat w(fin, fout);  // overwrite instead of accumulate
    gemm(w, x.transpose(), du, false);
    CHECK(rel_diff(w, ref - Eigen::MatrixXd::Constant(fin, fout, 0.5)) < 1e-5);
  }
  omp_set_num_threads(saved);
}

TEST_CASE("gemm: strided and transposed views, column-major destinations and double agree with a plain product") {
  // The operand shapes ChebConv hands to gemm (autograd/gemm.hpp passes them to BLAS as they are):
  // one mesh's rows of an interleaved buffer (outer stride larger than the row), its transpose,
  // a column block as the destination, and a column-major destination.
  using Strided = Eigen::Map<const Mat, 0, Eigen::OuterStride<>>;
  const int64_t V = 1201, KF = 54, B = 3, fout = 40;  // 2.6 M multiply-adds: the threaded split runs
  const Mat buf = random_mat(V, B * KF, 8), th = random_mat(KF, fout, 9), gy = random_mat(V, fout, 10);
  const Strided t1(buf.data() + KF, V, KF, Eigen::OuterStride<>(B * KF));  // mesh 1 of 3
  const Eigen::MatrixXd t1d = t1.cast<double>();
  const int saved = omp_get_max_threads();
  for (int threads : {1, 2}) {
    omp_set_num_threads(threads);
    Mat y = Mat::Constant(V, 2 * fout, 3.0f);
    gemm(y.middleCols(fout, fout), t1, th, false);
    CHECK(rel_diff(y.middleCols(fout, fout), t1d * th.cast<double>()) < 1e-5);
    CHECK((y.leftCols(fout).array() == 3.0f).all());
    Mat dth = Mat::Zero(KF, fout);
    gemm(dth, t1.transpose(), gy, true);
    CHECK(rel_diff(dth, t1d.transpose() * gy.cast<double>()) < 1e-5);
    Eigen::MatrixXf cm(V, fout);  // column-major destination
    gemm(cm, t1, th, false);
    CHECK((cm.cast<double>() - t1d * th.cast<double>()).cwiseAbs().maxCoeff() < 1e-4);
    RowMatrix<double> ad = t1d, bd = th.cast<double>(), cd(V, fout);
    gemm(cd, ad, bd, false);
    CHECK((cd - t1d * th.cast<double>()).cwiseAbs().maxCoeff() < 1e-12);
  }
  omp_set_num_threads(saved);
}

TEST_CASE("gemm: overwriting ignores what the destination held, NaN included, and touches nothing around it") {
  // Tensor buffers come back from the block cache holding old values (autograd/block_cache.hpp);
  // an overwriting product must not add to them, whichever way it clears them (gemm.hpp clears the
  // destination itself and asks BLAS to accumulate).
  const float nan = std::nanf("");
  const Mat a = random_mat(600, 70, 11), b = random_mat(70, 64, 12);  // 2.7 M multiply-adds: split
  const Eigen::MatrixXd ref = a.cast<double>() * b.cast<double>();
  const int saved = omp_get_max_threads();
  for (int threads : {1, 2}) {
    omp_set_num_threads(threads);
    Mat wide = Mat::Constant(600, 3 * 64, nan);
    wide.leftCols(64).setConstant(7.0f);
    wide.rightCols(64).setConstant(-7.0f);
    gemm(wide.middleCols(64, 64), a, b, false);  // rows 3 * 64 apart
    CHECK(rel_diff(wide.middleCols(64, 64), ref) < 1e-5);
    CHECK((wide.leftCols(64).array() == 7.0f).all());
    CHECK((wide.rightCols(64).array() == -7.0f).all());
    Eigen::MatrixXf cm = Eigen::MatrixXf::Constant(600, 64, nan);  // column-major, contiguous
    gemm(cm, a, b, false);
    CHECK((cm.cast<double>() - ref).cwiseAbs().maxCoeff() < 1e-4);
    Mat flat = Mat::Constant(600, 64, nan);
    gemm(flat, a, b, false);
    CHECK(rel_diff(flat, ref) < 1e-5);
  }
  omp_set_num_threads(saved);
}

TEST_CASE("gemm: a product of at most four rows streams B once and gives the same bits on any thread count") {
  // A batch of one through a Dense layer (y = x W) and its dx (dy W^T): B stored by rows and by
  // columns, with and without accumulation, against a double product.
  const int before = omp_get_max_threads();
  for (int64_t m : {1, 3, 4})
    for (auto [k, n] : {std::pair<int64_t, int64_t>{300, 9000}, {5000, 70}, {70, 5000}}) {
      CAPTURE(m);
      CAPTURE(k);
      CAPTURE(n);
      const Mat x = random_mat(m, k, 40 + uint64_t(m)), w = random_mat(k, n, 41), wt = random_mat(n, k, 42);
      const Mat c0 = random_mat(m, n, 43);
      const Eigen::MatrixXd xd = x.cast<double>();
      Mat y1 = c0, y2 = c0, z1(m, n), z2(m, n);
      for (int threads : {1, 2}) {
        omp_set_num_threads(threads);
        Mat& y = threads == 1 ? y1 : y2;
        Mat& z = threads == 1 ? z1 : z2;
        gemm(y, x, w, true);
        gemm(z, x, wt.transpose(), false);
      }
      omp_set_num_threads(before);
      CHECK(rel_diff(y1, c0.cast<double>() + xd * w.cast<double>()) < 1e-5);
      CHECK(rel_diff(z1, xd * wt.cast<double>().transpose()) < 1e-5);
      CHECK((y1.array() == y2.array()).all());
      CHECK((z1.array() == z2.array()).all());
    }
}

TEST_CASE(
    "gemm: a batch of up to 16 rows through a Dense layer agrees with a plain product, bit-equal across threads") {
  // The forward x W (B by rows, read in place) and dx = dy W^T (B by columns, computed as W dy^T),
  // on each kernel this CPU has (the small-batch path is AVX-512's; AVX2 takes the general one):
  // partial strips, inner dimensions past a block (512 forward, 2048 for dx), A stored both ways,
  // accumulating onto a matrix and overwriting one full of NaN.
  const int before = omp_get_max_threads();
  for (const char* isa : {"avx512", "avx2"}) {
    if (!detail::use_packed_sgemm_isa(isa)) continue;
    for (int64_t m : {1, 2, 5, 8, 9, 16})
      for (auto [k, n] : {std::pair<int64_t, int64_t>{300, 9000}, {4500, 70}, {64, 1100}, {1100, 300}}) {
        CAPTURE(isa);
        CAPTURE(m);
        CAPTURE(k);
        CAPTURE(n);
        const Mat x = random_mat(m, k, 50 + uint64_t(m)), w = random_mat(k, n, 51), wt = random_mat(n, k, 52);
        const Mat c0 = random_mat(m, n, 53);
        const Mat xt = x.transpose();  // A column-major: x as a transposed view of its transpose
        const Eigen::MatrixXd xd = x.cast<double>();
        Mat y[2], z[2], u[2];
        for (int threads : {1, 2}) {
          omp_set_num_threads(threads);
          Mat& yy = y[threads - 1];
          Mat& zz = z[threads - 1];
          Mat& uu = u[threads - 1];
          yy = c0;
          zz = Mat::Constant(m, n, NAN);
          uu = c0;
          gemm(yy, x, w, true);
          gemm(zz, x, wt.transpose(), false);
          gemm(uu, xt.transpose(), wt.transpose(), true);
        }
        omp_set_num_threads(before);
        CHECK(rel_diff(y[0], c0.cast<double>() + xd * w.cast<double>()) < 1e-5);
        CHECK(rel_diff(z[0], xd * wt.cast<double>().transpose()) < 1e-5);
        CHECK(rel_diff(u[0], c0.cast<double>() + xd * wt.cast<double>().transpose()) < 1e-5);
        // one thread per output element (AVX-512, or at most 4 rows); else a BLAS split by threads
        if (std::string(isa) == "avx512" || m <= 4) {
          CHECK((y[0].array() == y[1].array()).all());
          CHECK((z[0].array() == z[1].array()).all());
          CHECK((u[0].array() == u[1].array()).all());
        }
      }
  }
  detail::use_packed_sgemm_isa("");
  omp_set_num_threads(before);
}

TEST_CASE("gemm: products with fewer than 16 output columns agree with a plain product") {
  // The narrow layers' U = x Theta (many rows, 3 or 9 columns) and dTheta = x^T dU (64 rows from a
  // deep inner dimension, A a transposed view): our AVX-512 paths where the CPU has them.
  const int before = omp_get_max_threads();
  for (int64_t n : {1, 3, 9, 15}) {
    CAPTURE(n);
    const Mat x = random_mat(3001, 64, 60), th = random_mat(64, n, 61), c0 = random_mat(3001, n, 62);
    Mat u[2];
    for (int threads : {1, 2}) {
      omp_set_num_threads(threads);
      u[threads - 1] = c0;
      gemm(u[threads - 1], x, th, true);
    }
    CHECK(rel_diff(u[0], c0.cast<double>() + x.cast<double>() * th.cast<double>()) < 1e-5);
    CHECK((u[0].array() == u[1].array()).all());  // a row's sum does not depend on the split
    const Mat xs = random_mat(5000, 64, 63), du = random_mat(5000, n, 64);
    for (int threads : {1, 2}) {
      omp_set_num_threads(threads);
      Mat d = Mat::Constant(64, n, NAN);
      gemm(d, xs.transpose(), du, false);
      CHECK(rel_diff(d, xs.cast<double>().transpose() * du.cast<double>()) < 1e-5);
    }
  }
  omp_set_num_threads(before);
}
