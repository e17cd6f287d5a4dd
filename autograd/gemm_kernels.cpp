// Our single-threaded FP32 GEMM (gemm_kernels.hpp): B packed into NR-column strips, A read in place,
// an MR x NR register tile per micro-kernel call, AVX-512 or AVX2 chosen at run time.
#include "autograd/gemm_kernels.hpp"

#include <immintrin.h>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <string>
#include <vector>

#include "autograd/gemm_tile.hpp"

namespace mg::ag::detail {

namespace {

using namespace gemm_tile;

constexpr int kMrYmm = 6, kNrYmm = 16;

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

std::vector<Tile>& tile_buffer() {
  thread_local std::vector<Tile> buf;
  return buf;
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
    add_transposed(ct.data(), m, m, n, c, ldc, accumulate);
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
}  // namespace

bool gemm_tile::zmm_active() { return isa().mr == kMrZmm; }

}  // namespace mg::ag::detail
