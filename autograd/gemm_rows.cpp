// Our FP32 kernels for the products that packing would only lengthen (gemm_kernels.hpp): a few rows
// of A against a weight matrix read in place, rows of A against one packed 16-column strip, and a
// batch of one's dot products.
#include "autograd/gemm_kernels.hpp"

#include <immintrin.h>

#include <algorithm>
#include <vector>

#include "autograd/gemm_tile.hpp"

namespace mg::ag::detail {

namespace {
using namespace gemm_tile;

// A few rows against a wide B read in place (stream_b_sgemm): MR rows (1, 2, 4 or 8; 16 rows are
// two tiles) by 48 columns, the A rows of an inner block copied side by side. Each 48-column strip
// of B is read from memory once, by the first tile, which fetches the strip two ahead of it; the
// second tile finds it in cache. A strip narrower than 48 is copied zero-padded first, so that
// no load runs past B's last row.
template <int MR>
void stream_b(int64_t m, int64_t n, int64_t k, const float* a, int64_t ars, int64_t acs, const float* b, int64_t brs,
              float* c, int64_t ldc, bool accumulate) {
  constexpr int NV = 3, NR = 16 * NV;
  const int tiles = int((m + MR - 1) / MR);
  const int64_t KC = k <= 1024 ? k : 512;
  std::vector<float>& apack = scratch<Scratch::A>();
  if (int64_t(apack.size()) < tiles * MR * KC) apack.resize(size_t(tiles * MR * KC));
  std::vector<float>& edge = scratch<Scratch::B>();
  if (int64_t(edge.size()) < KC * NR) edge.resize(size_t(KC * NR));
  for (int64_t pc = 0; pc < k; pc += KC) {
    const int64_t kc = std::min(KC, k - pc);
    for (int q = 0; q < tiles; ++q)
      for (int64_t p = 0; p < kc; ++p)
        for (int i = 0; i < MR; ++i) {
          const int64_t r = int64_t(q) * MR + i;
          apack[size_t((q * kc + p) * MR + i)] = r < m ? a[r * ars + (pc + p) * acs] : 0.0f;
        }
    for (int64_t jr = 0; jr < n; jr += NR) {
      const int cols = int(std::min<int64_t>(NR, n - jr));
      const float* bj = b + pc * brs + jr;
      int64_t bs = brs;
      if (cols < NR) {
        pack_b(bj, brs, 1, kc, cols, NR, edge.data());
        bj = edge.data();
        bs = NR;
      }
      for (int q = 0; q < tiles; ++q) {
        Tile t{kc,   apack.data() + q * kc * MR, 1,   MR,
               bj,   c + q * MR * ldc + jr,      ldc, int(std::min<int64_t>(MR, m - q * MR)),
               cols, !accumulate && pc == 0};
        t.bs = bs;
        // the strip two ahead, in the order the strips are visited (into the next inner block)
        const int64_t ahead = jr / NR + 2, per_block = (n + NR - 1) / NR;
        const int64_t pn = pc + (ahead / per_block) * KC, jn = (ahead % per_block) * NR;
        if (q == 0 && pn < k) {
          t.bpf = b + pn * brs + jn;
          t.pfs = brs;
          tile_zmm<MR, NV, ALayout::Columns, true>(t);
        } else tile_zmm<MR, NV, ALayout::Columns>(t);
      }
    }
  }
}

// Rows of A read in place against one packed 16-column strip (rows_by_strip_sgemm): 12 rows a tile,
// the last rows 8, 4, 2 and 1 at a time, over inner blocks of 2048 whose strip (128 KB) stays in L2
// while every tile passes it; each tile fetches the next tile's rows as it goes.
template <int MR>
void strip_tile(int64_t kc, const float* a, int64_t ars, const float* strip, float* c, int64_t ldc, int cols,
                bool overwrite) {
  Tile t{kc, a, ars, 1, strip, c, ldc, MR, cols, overwrite};
  t.bs = 16;
  t.apf = MR * ars;
  tile_zmm<MR, 1, ALayout::RowsApart, false, true>(t);
}

// M (1-4) rows of A against J columns of B stored by columns (each contiguous over p): J * M dot
// products in 16 lanes each, four columns at a time so that enough chains of fused multiply-adds
// are in flight to keep up with memory (rows_dot_sgemm). The tail of p goes through masked loads.
template <int M, int J>
__attribute__((target("avx512f"))) void dot_tile(int64_t k, const float* a, const float* const* bj, float* c,
                                                 int64_t ldc, bool accumulate) {
  __m512 acc[J][M];
  for (int q = 0; q < J; ++q)
    for (int r = 0; r < M; ++r) acc[q][r] = _mm512_setzero_ps();
  int64_t p = 0;
  for (; p + 16 <= k; p += 16) {
    __m512 av[M];
#pragma GCC unroll 4
    for (int r = 0; r < M; ++r) av[r] = _mm512_loadu_ps(a + r * k + p);
#pragma GCC unroll 4
    for (int q = 0; q < J; ++q) {
      const __m512 w = _mm512_loadu_ps(bj[q] + p);
#pragma GCC unroll 4
      for (int r = 0; r < M; ++r) acc[q][r] = _mm512_fmadd_ps(av[r], w, acc[q][r]);
    }
  }
  if (p < k) {
    const __mmask16 mk = __mmask16((1u << (k - p)) - 1u);
    __m512 av[M];
    for (int r = 0; r < M; ++r) av[r] = _mm512_maskz_loadu_ps(mk, a + r * k + p);
    for (int q = 0; q < J; ++q) {
      const __m512 w = _mm512_maskz_loadu_ps(mk, bj[q] + p);
      for (int r = 0; r < M; ++r) acc[q][r] = _mm512_fmadd_ps(av[r], w, acc[q][r]);
    }
  }
  for (int q = 0; q < J; ++q)
    for (int r = 0; r < M; ++r) {
      alignas(64) float lane[16];
      _mm512_store_ps(lane, acc[q][r]);
      float sum = 0;
      for (int i = 0; i < 16; ++i) sum += lane[i];
      float& out = c[r * ldc + q];
      out = accumulate ? out + sum : sum;
    }
}

template <int M>
void dot_rows(int64_t n, int64_t k, const float* a, const float* b, int64_t bld, float* c, int64_t ldc,
              bool accumulate) {
  int64_t j = 0;
  for (; j + 4 <= n; j += 4) {
    const float* bj[4] = {b + j * bld, b + (j + 1) * bld, b + (j + 2) * bld, b + (j + 3) * bld};
    dot_tile<M, 4>(k, a, bj, c + j, ldc, accumulate);
  }
  for (; j < n; ++j) {
    const float* bj[1] = {b + j * bld};
    dot_tile<M, 1>(k, a, bj, c + j, ldc, accumulate);
  }
}

}  // namespace

bool rows_dot_sgemm(int64_t m, int64_t n, int64_t k, const float* a, const float* b, int64_t bld, float* c, int64_t ldc,
                    bool accumulate) {
  if (!gemm_tile::zmm_active() || m < 1 || m > 4 || n <= 0 || k <= 0) return false;
  if (m == 1) dot_rows<1>(n, k, a, b, bld, c, ldc, accumulate);
  else if (m == 2) dot_rows<2>(n, k, a, b, bld, c, ldc, accumulate);
  else if (m == 3) dot_rows<3>(n, k, a, b, bld, c, ldc, accumulate);
  else dot_rows<4>(n, k, a, b, bld, c, ldc, accumulate);
  return true;
}

bool stream_b_sgemm(int64_t m, int64_t n, int64_t k, const float* a, int64_t ars, int64_t acs, const float* b,
                    int64_t brs, float* c, int64_t ldc, bool accumulate) {
  if (!gemm_tile::zmm_active() || m < 1 || m > 16 || n <= 0 || k <= 0) return false;
  if (m == 1) stream_b<1>(m, n, k, a, ars, acs, b, brs, c, ldc, accumulate);
  else if (m == 2) stream_b<2>(m, n, k, a, ars, acs, b, brs, c, ldc, accumulate);
  else if (m <= 4) stream_b<4>(m, n, k, a, ars, acs, b, brs, c, ldc, accumulate);
  else stream_b<8>(m, n, k, a, ars, acs, b, brs, c, ldc, accumulate);
  return true;
}

bool rows_by_strip_sgemm(int64_t m, int64_t k, const float* a, int64_t ars, const float* strip, int cols, float* c,
                         int64_t ldc, bool accumulate) {
  if (!gemm_tile::zmm_active() || cols < 1 || cols > 16 || k <= 0) return false;
  constexpr int64_t KB = 2048;
  for (int64_t pc = 0; pc < k; pc += KB) {
    const int64_t kc = std::min(KB, k - pc);
    const bool over = !accumulate && pc == 0;
    const float *ab = a + pc, *sb = strip + pc * 16;
    int64_t i = 0;
    for (; i + 12 <= m; i += 12) strip_tile<12>(kc, ab + i * ars, ars, sb, c + i * ldc, ldc, cols, over);
    for (; i + 8 <= m; i += 8) strip_tile<8>(kc, ab + i * ars, ars, sb, c + i * ldc, ldc, cols, over);
    for (; i + 4 <= m; i += 4) strip_tile<4>(kc, ab + i * ars, ars, sb, c + i * ldc, ldc, cols, over);
    for (; i + 2 <= m; i += 2) strip_tile<2>(kc, ab + i * ars, ars, sb, c + i * ldc, ldc, cols, over);
    for (; i < m; ++i) strip_tile<1>(kc, ab + i * ars, ars, sb, c + i * ldc, ldc, cols, over);
  }
  return true;
}

}  // namespace mg::ag::detail
