#pragma once
// Our own single-threaded FP32 GEMM for one thread's slab (autograd/gemm.cpp calls it; the split
// over threads stays there): C (m x n, row-major, leading dimension ldc) = or += A * B, where
// element (i, p) of A is a[i * ars + p * acs] and element (p, j) of B is b[p * brs + j * bcs], so
// either operand may be row- or column-major, a transposed view or a strided block.
//
// The design (docs/autograd.md, "Our GEMM"): B is packed into strips of NR columns (zero-padded),
// a block of them sized to stay in L2; A is read where it lies (a micro-kernel broadcasts each of
// its MR rows' values in turn), and only a last partial group of rows is copied to a zero-padded
// panel. The micro-kernel keeps an MR x NR tile of C in registers (AVX-512: 12 x 32 in 24 zmm;
// AVX2 + FMA: 6 x 16 in 12 ymm), chosen at run time so that a build without -march=native runs
// the wide units too. Each element of C is one chain of fused multiply-adds over p in order, a
// block of inner indices at a time, added to C block by block: the result depends only on the
// shapes, never on timing or on which other rows are computed.
#include <cstdint>

namespace mg::ag::detail {

// Which micro-kernel this CPU runs: "avx512" (12 x 32), "avx2" (6 x 16) or "" (none: the caller
// uses BLAS or Eigen instead).
const char* packed_sgemm_isa();

// Runs the named kernel ("avx512" or "avx2"; "" = the widest again) from now on, so that the suite
// checks both on a machine that has both; false, and nothing changed, when the CPU lacks it.
bool use_packed_sgemm_isa(const char* name);

// C (+)= A * B as described above; false (and nothing touched) when the CPU has no kernel.
bool packed_sgemm(int64_t m, int64_t n, int64_t k, const float* a, int64_t ars, int64_t acs, const float* b,
                  int64_t brs, int64_t bcs, float* c, int64_t ldc, bool accumulate);

// C (m x n) (+)= A * B for 1 <= m <= 16 rows of A against a row-major B (row p at b + p * brs)
// read where it lies, not packed: a Dense layer's forward on a small batch is a pass over its
// weights, which packing would read twice and write once (docs/autograd.md, "Our GEMM"). Each
// element of C is summed over p in order, in blocks of 512 for a deeper inner dimension. False
// (nothing touched) without AVX-512.
bool stream_b_sgemm(int64_t m, int64_t n, int64_t k, const float* a, int64_t ars, int64_t acs, const float* b,
                    int64_t brs, float* c, int64_t ldc, bool accumulate);

// C (m x cols) (+)= A * S for a row-major A (row i at a + i * ars) and S, k x 16 values packed
// row by row (columns past cols zero), 1 <= cols <= 16: a Dense layer's dx on a small batch as its
// transpose, the weights' rows against the batch's gradient rows. Each element of C is summed
// over p in order, in blocks of 2048. False (nothing touched) without AVX-512.
bool rows_by_strip_sgemm(int64_t m, int64_t k, const float* a, int64_t ars, const float* strip, int cols, float* c,
                         int64_t ldc, bool accumulate);

// C (m x n) (+)= A * B for 1 <= m <= 4 rows of A, stored contiguously (row r at a + r * k), and a B
// stored by columns (column j at b + j * bld, contiguous over p): a batch of one's dx through a
// Dense layer, each output a dot product in 16 lanes summed in a fixed order, four columns at a
// time. False (nothing touched) without AVX-512.
bool rows_dot_sgemm(int64_t m, int64_t n, int64_t k, const float* a, const float* b, int64_t bld, float* c, int64_t ldc,
                    bool accumulate);

}  // namespace mg::ag::detail
