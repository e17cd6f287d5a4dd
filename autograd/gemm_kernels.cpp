// Our single-threaded FP32 GEMM (gemm_kernels.hpp): B packed into NR-column strips, A read in place,
// an MR x NR register tile per micro-kernel call, AVX-512 or AVX2 chosen at run time.
#include "autograd/gemm_kernels.hpp"

#include <immintrin.h>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <string>
#include <vector>

namespace mg::ag::detail {

namespace {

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
constexpr int kMrYmm = 6, kNrYmm = 16;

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

template <ALayout L>
__attribute__((target("avx2,fma"))) void tile_ymm(const Tile& t) {
  prefetch_c(t, 16, kNrYmm);
  __m256 c0[kMrYmm], c1[kMrYmm];
  for (int i = 0; i < kMrYmm; ++i) c0[i] = c1[i] = _mm256_setzero_ps();
  const float* bp = t.b;
  for (int64_t p = 0; p < t.kc; ++p, bp += t.bs) {
    const __m256 b0 = _mm256_loadu_ps(bp), b1 = _mm256_loadu_ps(bp + 8);
#pragma GCC unroll 6
    for (int i = 0; i < kMrYmm; ++i) {
      const float av = L == ALayout::Columns ? t.a[p * t.acs + i] : t.a[i * t.ars + p];
      const __m256 ai = _mm256_set1_ps(av);
      c0[i] = _mm256_fmadd_ps(ai, b0, c0[i]);
      c1[i] = _mm256_fmadd_ps(ai, b1, c1[i]);
    }
  }
  alignas(32) float tile[kMrYmm][kNrYmm];
  for (int i = 0; i < kMrYmm; ++i) {
    _mm256_store_ps(tile[i], c0[i]);
    _mm256_store_ps(tile[i] + 8, c1[i]);
  }
  for (int i = 0; i < t.rows; ++i) {
    float* ci = t.c + i * t.ldc;
    if (t.overwrite) std::memcpy(ci, tile[i], size_t(t.cols) * sizeof(float));
    else
      for (int j = 0; j < t.cols; ++j) ci[j] += tile[i][j];
  }
}

struct Isa {
  int mr = 0, nr = 0;
  void (*rows_apart)(const Tile&) = nullptr;
  void (*columns)(const Tile&) = nullptr;
  void (*rows_apart_fetching)(const Tile&) = nullptr;  // rows_apart, fetching the next panel's rows
  void (*columns_fetching)(const Tile&) = nullptr;     // columns, fetching the next inner block
  const char* name = "";
};

Isa isa_named(const std::string& name) {
  __builtin_cpu_init();
  const bool zmm = __builtin_cpu_supports("avx512f");
  const bool ymm = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  if ((name == "avx512" || name.empty()) && zmm)
    return {kMrZmm,
            kNrZmm,
            tile_zmm<kMrZmm, 2, ALayout::RowsApart>,
            tile_zmm<kMrZmm, 2, ALayout::Columns>,
            tile_zmm<kMrZmm, 2, ALayout::RowsApart, false, true>,
            tile_zmm<kMrZmm, 2, ALayout::Columns, false, true>,
            "avx512"};
  if ((name == "avx2" || name.empty()) && ymm)
    return {kMrYmm, kNrYmm, tile_ymm<ALayout::RowsApart>, tile_ymm<ALayout::Columns>, nullptr, nullptr, "avx2"};
  return {};
}

// The widest kernel the CPU runs, unless a test has chosen another (use_packed_sgemm_isa).
std::atomic<const Isa*> chosen{nullptr};
const Isa& isa() {
  static const Isa widest = isa_named("");
  const Isa* c = chosen.load(std::memory_order_acquire);
  return c ? *c : widest;
}

// A thread's scratch, kept between calls so that a step allocates nothing: its packed B block
// (kc x nc), its copied A panels, a transposed product and the tiles of a call.
enum class Scratch { B, A, Transposed };
template <Scratch S>
std::vector<float>& scratch() {
  thread_local std::vector<float> buf;
  return buf;
}
std::vector<Tile>& tile_buffer() {
  thread_local std::vector<Tile> buf;
  return buf;
}

// B[p0 .. p0+kc)[j0 .. j0+nc) into strips of nr columns: strip s holds, for each p, the nr values
// B(p, j0 + s*nr + 0..nr), zero past nc. Row by row, so that a row-major B is read in order: the
// deep products' B comes from memory once, and the prefetchers follow a row better than a strip.
void pack_b(const float* b, int64_t brs, int64_t bcs, int64_t kc, int64_t nc, int nr, float* out) {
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

}  // namespace

const char* packed_sgemm_isa() { return isa().name; }

bool use_packed_sgemm_isa(const char* name) {
  static const Isa zmm = isa_named("avx512"), ymm = isa_named("avx2"), widest = isa_named("");
  const std::string n = name ? name : "";
  const Isa* s = n.empty() ? &widest : n == "avx512" ? &zmm : n == "avx2" ? &ymm : nullptr;
  if (!s || (!n.empty() && !s->mr)) return false;
  chosen.store(s, std::memory_order_release);
  return true;
}

namespace {
void blocked_sgemm(const Isa& s, int64_t m, int64_t n, int64_t k, const float* a, int64_t ars, int64_t acs,
                   const float* b, int64_t brs, int64_t bcs, float* c, int64_t ldc, bool accumulate, bool transposed);
}  // namespace

bool packed_sgemm(int64_t m, int64_t n, int64_t k, const float* a, int64_t ars, int64_t acs, const float* b,
                  int64_t brs, int64_t bcs, float* c, int64_t ldc, bool accumulate) {
  const Isa& s = isa();
  if (!s.mr) return false;
  blocked_sgemm(s, m, n, k, a, ars, acs, b, brs, bcs, c, ldc, accumulate, false);
  return true;
}

namespace {
// `transposed`: this is the C^T of a few-rows product (below), whose rows are always read in place.
void blocked_sgemm(const Isa& s, int64_t m, int64_t n, int64_t k, const float* a, int64_t ars, int64_t acs,
                   const float* b, int64_t brs, int64_t bcs, float* c, int64_t ldc, bool accumulate, bool transposed) {
  if (m <= 0 || n <= 0) return;
  if (k <= 0) {
    if (!accumulate)
      for (int64_t i = 0; i < m; ++i) std::fill(c + i * ldc, c + i * ldc + n, 0.0f);
    return;
  }
  // Few rows from a deep inner dimension, wider than tall (a weight gradient x^T dU: 128 x 768 from
  // 75 272 rows a thread): computed as its transpose C^T = B^T A^T, whose many rows are read in
  // place against a small packed block of A, into a buffer then added to C transposed. Computed
  // as it stands, its packed A panels and B strips do not both stay in cache (bench/README.md,
  // "Our GEMM").
  if (!transposed && m <= 256 && k > 1024 && n > m) {
    std::vector<float>& ct = scratch<Scratch::Transposed>();
    if (int64_t(ct.size()) < n * m) ct.resize(size_t(n * m));
    blocked_sgemm(s, n, m, k, b, bcs, brs, a, acs, ars, ct.data(), m, false, true);
    for (int64_t i = 0; i < m; ++i) {
      float* ci = c + i * ldc;
      if (accumulate)
        for (int64_t j = 0; j < n; ++j) ci[j] += ct[size_t(j * m + i)];
      else
        for (int64_t j = 0; j < n; ++j) ci[j] = ct[size_t(j * m + i)];
    }
    return;
  }
  const int mr = s.mr, nr = s.nr;
  // An inner dimension up to 1024 is one block, so C is read and written once; a deeper one goes in
  // blocks of 384. B's block is at most 1.5 MB: a deep product then packs its A panels once for
  // all of a 768-wide B instead of re-reading A from memory per block (bench/README.md, "Our GEMM").
  const int64_t KC = k <= 1024 ? k : 384;
  const int64_t budget = int64_t(1536) * 1024 / int64_t(sizeof(float));
  const int64_t NC = std::max<int64_t>(nr, budget / KC / nr * nr);
  std::vector<float>& bpack = scratch<Scratch::B>();
  const int64_t need = KC * ((std::min(NC, n) + nr - 1) / nr * nr);
  if (int64_t(bpack.size()) < need) bpack.resize(size_t(need));
  // A few rows (a weight gradient x^T dU: Fin rows from a deep inner dimension) are packed whole
  // for each inner block and each B strip then meets every panel while it is in L1; many rows are
  // read in place, a panel at a time against every strip (its rows stay in L1).
  const bool few_rows = m <= 256 && !transposed;
  const int64_t panels = (m + mr - 1) / mr;
  std::vector<float>& apack = scratch<Scratch::A>();
  const int64_t a_need = few_rows ? panels * mr * KC : mr * KC;
  if (int64_t(apack.size()) < a_need) apack.resize(size_t(a_need));
  const bool rows_apart = acs == 1, columns = ars == 1;
  for (int64_t jc = 0; jc < n; jc += NC) {
    const int64_t nc = std::min(NC, n - jc);
    for (int64_t pc = 0; pc < k; pc += KC) {
      const int64_t kc = std::min(KC, k - pc);
      pack_b(b + pc * brs + jc * bcs, brs, bcs, kc, nc, nr, bpack.data());
      // Panel ic's tile: read in place when it has mr rows in a layout the kernel takes, else copied
      // zero-padded with its columns side by side (into slot `slot` of the A buffer).
      auto panel = [&](int64_t ic, int64_t slot) {
        const int rows = int(std::min<int64_t>(mr, m - ic));
        const float* a0 = a + ic * ars + pc * acs;
        Tile t{kc, a0, ars, acs, nullptr, nullptr, ldc, rows, 0, !accumulate && pc == 0};
        if (!few_rows && rows == mr && (rows_apart || columns)) return t;
        float* dst = apack.data() + slot * mr * kc;
        for (int64_t p = 0; p < kc; ++p)
          for (int i = 0; i < mr; ++i) dst[p * mr + i] = i < rows ? a0[i * ars + p * acs] : 0.0f;
        t.a = dst;
        t.ars = 1;
        t.acs = mr;
        return t;
      };
      auto run = [&](Tile& t, int64_t jr) {
        t.b = bpack.data() + (jr / nr) * kc * nr;
        t.bs = nr;
        t.c = c + t.c_row * ldc + jc + jr;
        t.cols = int(std::min<int64_t>(nr, nc - jr));
        if (t.acs != 1) (jr == 0 && s.columns_fetching && t.apf ? s.columns_fetching : s.columns)(t);
        else if (jr == 0 && s.rows_apart_fetching && t.apf) s.rows_apart_fetching(t);
        else s.rows_apart(t);
      };
      if (few_rows) {
        std::vector<Tile>& tiles = tile_buffer();
        tiles.clear();
        for (int64_t q = 0; q < panels; ++q) {
          tiles.push_back(panel(q * mr, q));
          tiles.back().c_row = q * mr;
        }
        for (int64_t jr = 0; jr < nc; jr += nr)
          for (Tile& t : tiles) run(t, jr);
      } else {
        for (int64_t ic = 0; ic < m; ic += mr) {
          Tile t = panel(ic, 0);
          t.c_row = ic;
          if (t.acs == 1 && ic + 2 * mr <= m) t.apf = mr * ars;                    // the next panel's rows, in place
          if (t.acs != 1 && t.a != apack.data() && pc + kc < k) t.apf = kc * acs;  // its next inner block
          for (int64_t jr = 0; jr < nc; jr += nr) run(t, jr);
        }
      }
    }
  }
}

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

bool has_zmm() { return isa().mr == kMrZmm; }
}  // namespace

bool rows_dot_sgemm(int64_t m, int64_t n, int64_t k, const float* a, const float* b, int64_t bld, float* c, int64_t ldc,
                    bool accumulate) {
  if (!has_zmm() || m < 1 || m > 4 || n <= 0 || k <= 0) return false;
  if (m == 1) dot_rows<1>(n, k, a, b, bld, c, ldc, accumulate);
  else if (m == 2) dot_rows<2>(n, k, a, b, bld, c, ldc, accumulate);
  else if (m == 3) dot_rows<3>(n, k, a, b, bld, c, ldc, accumulate);
  else dot_rows<4>(n, k, a, b, bld, c, ldc, accumulate);
  return true;
}

bool stream_b_sgemm(int64_t m, int64_t n, int64_t k, const float* a, int64_t ars, int64_t acs, const float* b,
                    int64_t brs, float* c, int64_t ldc, bool accumulate) {
  if (!has_zmm() || m < 1 || m > 16 || n <= 0 || k <= 0) return false;
  if (m == 1) stream_b<1>(m, n, k, a, ars, acs, b, brs, c, ldc, accumulate);
  else if (m == 2) stream_b<2>(m, n, k, a, ars, acs, b, brs, c, ldc, accumulate);
  else if (m <= 4) stream_b<4>(m, n, k, a, ars, acs, b, brs, c, ldc, accumulate);
  else stream_b<8>(m, n, k, a, ars, acs, b, brs, c, ldc, accumulate);
  return true;
}

bool rows_by_strip_sgemm(int64_t m, int64_t k, const float* a, int64_t ars, const float* strip, int cols, float* c,
                         int64_t ldc, bool accumulate) {
  if (!has_zmm() || cols < 1 || cols > 16 || k <= 0) return false;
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
