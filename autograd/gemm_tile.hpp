#pragma once
// The AVX-512 register tile and the packing that our FP32 GEMM kernels share (gemm_kernels.cpp: the
// packed product of any shape; gemm_rows.cpp: the few-rows and thin products). Internal to
// autograd/: gemm_kernels.hpp is the interface.
#include <immintrin.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>

namespace mg::ag::detail::gemm_tile {

// Where a micro-kernel reads its MR rows of A: RowsApart = row-major (row i at a + i * ars, its
// values contiguous), else the MR values of one inner index side by side (a + p * acs + i), as a
// column-major operand, a transposed view and the zero-padded tail panel all are.
enum class ALayout { RowsApart, Columns };

// One MR x NR tile: C[0..rows)[0..cols) (+)= A-panel * B-strip over kc inner indices. The B strip
// holds kc rows of NR packed values. `overwrite` writes the sums (C is not read, so NaN in it is
// ignored); otherwise they are added to C.
struct Tile {
  int64_t kc;
  const float* a;
  int64_t ars, acs;
  const float* b;
  float* c;
  int64_t ldc;
  int rows, cols;
  bool overwrite;
  int64_t c_row = 0;           // the tile's first row of C (the macro loop's bookkeeping)
  int64_t bs = 0;              // from one inner index's NR values of B to the next: NR when packed
  const float* bpf = nullptr;  // B read in place: the same rows further on, fetched meanwhile
  int64_t pfs = 0;             // from one inner index's lines at bpf to the next
  int64_t apf = 0;             // A's rows read in place: the offset of the rows fetched meanwhile
};

constexpr int kMrZmm = 12, kNrZmm = 32;

// C's rows of the tile are fetched while the tile is computed: a layer's dx is read and written
// from memory (77 MB at batch 16), and a short tile (an inner dimension of 192) would otherwise
// wait for it at its end (bench/README.md, "Our GEMM").
inline void prefetch_c(const Tile& t, int lanes_per_line, int nr) {
  for (int i = 0; i < t.rows; ++i)
    for (int j = 0; j < nr; j += lanes_per_line)
      _mm_prefetch(reinterpret_cast<const char*>(t.c + i * t.ldc + j), _MM_HINT_T0);
}

// An MR x 16 NV tile in MR * NV zmm accumulators. PF: each inner index's NV lines of B at t.bpf are
// fetched as the tile goes, for B read in place (stream_b_sgemm), which the prefetchers do not
// follow across hundreds of rows.
// PFA (rows apart): every 16th inner index, the lines of the rows t.apf floats further on (the
// next tile's rows) are fetched, for rows_by_strip_sgemm, whose rows the prefetchers lose too.
template <int MR, int NV, ALayout L, bool PF = false, bool PFA = false>
__attribute__((target("avx512f"))) void tile_zmm(const Tile& t) {
  prefetch_c(t, 16, 16 * NV);
  __m512 c[MR][NV];
#pragma GCC unroll 16
  for (int i = 0; i < MR; ++i)
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v) c[i][v] = _mm512_setzero_ps();
  const float* bp = t.b;
  const float* pf = t.bpf;
  const float* ar[L == ALayout::Columns ? 1 : MR];
  if constexpr (L == ALayout::RowsApart)
    for (int i = 0; i < MR; ++i) ar[i] = t.a + i * t.ars;
  const float* ap = t.a;
  for (int64_t p = 0; p < t.kc; ++p, bp += t.bs) {
    __m512 b[NV];
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v) b[v] = _mm512_loadu_ps(bp + 16 * v);
    if constexpr (PF) {
#pragma GCC unroll 4
      for (int v = 0; v < NV; ++v) _mm_prefetch(reinterpret_cast<const char*>(pf + 16 * v), _MM_HINT_T0);
      pf += t.pfs;
    }
    if constexpr (PFA && L == ALayout::RowsApart) {
      if ((p & 15) == 0)
        for (int i = 0; i < MR; ++i) _mm_prefetch(reinterpret_cast<const char*>(ar[i] + p + t.apf), _MM_HINT_T0);
    }
    if constexpr (PFA && L == ALayout::Columns) _mm_prefetch(reinterpret_cast<const char*>(ap + t.apf), _MM_HINT_T0);
#pragma GCC unroll 16
    for (int i = 0; i < MR; ++i) {
      const __m512 ai = _mm512_set1_ps(L == ALayout::Columns ? ap[i] : ar[i][p]);
#pragma GCC unroll 4
      for (int v = 0; v < NV; ++v) c[i][v] = _mm512_fmadd_ps(ai, b[v], c[i][v]);
    }
    if constexpr (L == ALayout::Columns) ap += t.acs;
  }
  __mmask16 mask[NV];
  for (int v = 0; v < NV; ++v) {
    const int w = t.cols - 16 * v;
    mask[v] = __mmask16(w >= 16 ? 0xFFFFu : w > 0 ? (1u << w) - 1u : 0u);
  }
  for (int i = 0; i < t.rows; ++i) {
    float* ci = t.c + i * t.ldc;
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v) {
      if (t.overwrite) _mm512_mask_storeu_ps(ci + 16 * v, mask[v], c[i][v]);
      else
        _mm512_mask_storeu_ps(ci + 16 * v, mask[v],
                              _mm512_add_ps(_mm512_maskz_loadu_ps(mask[v], ci + 16 * v), c[i][v]));
    }
  }
}

// A thread's scratch, kept between calls so that a step allocates nothing: its packed B block
// (kc x nc), its copied A panels and a transposed product.
enum class Scratch { B, A, Transposed };
template <Scratch S>
inline std::vector<float>& scratch() {
  thread_local std::vector<float> buf;
  return buf;
}
// B[p0 .. p0+kc)[j0 .. j0+nc) into strips of nr columns: strip s holds, for each p, the nr values
// B(p, j0 + s*nr + 0..nr), zero past nc. Row by row, so that a row-major B is read in order: the
// deep products' B comes from memory once, and the prefetchers follow a row better than a strip.
inline void pack_b(const float* b, int64_t brs, int64_t bcs, int64_t kc, int64_t nc, int nr, float* out) {
  const int64_t strips = (nc + nr - 1) / nr;
  for (int64_t p = 0; p < kc; ++p) {
    const float* row = b + p * brs;
    for (int64_t s = 0; s < strips; ++s) {
      const int64_t w = std::min<int64_t>(nr, nc - s * nr);
      float* o = out + (s * kc + p) * nr;
      const float* r = row + s * nr * bcs;
      if (bcs == 1) std::memcpy(o, r, size_t(w) * sizeof(float));
      else
        for (int64_t j = 0; j < w; ++j) o[j] = r[j * bcs];
      for (int64_t j = w; j < nr; ++j) o[j] = 0.0f;
    }
  }
}

// C (m x n) (+)= the transpose of ct (column i of C at ct + i, row j of ct at ct + j * ldct): the
// products computed as their transpose, C^T = B^T A^T, land through here.
inline void add_transposed(const float* ct, int64_t ldct, int64_t m, int64_t n, float* c, int64_t ldc,
                           bool accumulate) {
  for (int64_t i = 0; i < m; ++i) {
    float* ci = c + i * ldc;
    if (accumulate)
      for (int64_t j = 0; j < n; ++j) ci[j] += ct[j * ldct + i];
    else
      for (int64_t j = 0; j < n; ++j) ci[j] = ct[j * ldct + i];
  }
}

// Whether the AVX-512 tiles are the kernels in use (the CPU has them and no test chose AVX2).
bool zmm_active();

}  // namespace mg::ag::detail::gemm_tile
