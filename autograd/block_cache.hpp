#pragma once
// BlockCache: where large tensor buffers come from and go back to.
//
// Why: on this machine the first touch of fresh 4 KiB pages runs at ~0.4 GB/s (bench/README.md, "Page first touch"), and
// glibc returns every block above its mmap threshold to the kernel on free. A training step
// that allocates and frees its activations (a 9409-vertex, batch-16 ChebConv keeps a 231 MB
// Tcat) would pay those page faults again every step. Instead, blocks of at least kMinBytes are
// mapped once, advised as transparent huge pages, and kept on a free list when released, so from
// the second step on a step touches only memory it has touched before.
//
// Reuse is best fit among cached blocks no more than 25 % larger than the request; the cache
// holds at most limit() bytes of free blocks (MESHGRAD_CACHE_MB, default 8192) and unmaps the
// rest. Contents of a reused block are whatever was there: callers that need zeros write them.
// Under AddressSanitizer the cache is bypassed so that use-after-free is still caught.
//
// Smaller buffers (and Eigen's GEMM packing blocks, malloc'ed on every product) come from glibc,
// whose defaults hand freed memory back too: blocks above a sliding mmap threshold are unmapped
// on free, and the heap top is trimmed past 128 KiB. Each step then faulted in fresh huge pages
// again: 130 faults a step, clear_page 10 % of a V = 2000, batch-16 step's cycles. Fixing both
// thresholds keeps that memory in the heap for the next step (1 fault a step).
#include <sys/mman.h>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <map>
#include <mutex>
#include <new>

namespace mg::ag {

#if defined(__SANITIZE_ADDRESS__)
#define MG_BLOCK_CACHE_BYPASS 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define MG_BLOCK_CACHE_BYPASS 1
#endif
#endif

namespace detail {
inline const bool malloc_keeps_memory = [] {
#if defined(__GLIBC__) && !defined(MG_BLOCK_CACHE_BYPASS)
  mallopt(M_MMAP_THRESHOLD, 32 << 20);  // glibc's largest allowed value
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
#endif
  return true;
}();
}  // namespace detail

class BlockCache {
 public:
  static constexpr size_t kMinBytes = size_t(1) << 20;
  static constexpr size_t kGranule = size_t(2) << 20;  // one x86-64 huge page

  // Never destroyed: tensors with static storage duration may release into it at exit.
  static BlockCache& instance() {
    static BlockCache* c = new BlockCache();
    return *c;
  }

  static bool cached_size(size_t bytes) {
#ifdef MG_BLOCK_CACHE_BYPASS
    (void)bytes;
    return false;
#else
    return bytes >= kMinBytes;
#endif
  }

  // A block of at least `bytes` (which must satisfy cached_size), aligned to kGranule.
  void* acquire(size_t bytes) {
    const size_t want = round_up(bytes);
    {
      std::lock_guard<std::mutex> lock(mu_);
      auto it = free_.lower_bound(want);
      if (it != free_.end() && it->first <= want + want / 4) {
        void* p = it->second;
        cached_ -= it->first;
        live_.emplace(p, it->first);
        free_.erase(it);
        ++hits_;
        return p;
      }
    }
    void* p = map_block(want);
    if (!p) {  // out of address space or memory: give the cache back and try once more
      trim();
      p = map_block(want);
      if (!p) throw std::bad_alloc();
    }
    std::lock_guard<std::mutex> lock(mu_);
    live_.emplace(p, want);
    mapped_ += want;
    ++misses_;
    return p;
  }

  void release(void* p) {
    if (!p) return;
    size_t size = 0;
    {
      std::lock_guard<std::mutex> lock(mu_);
      auto it = live_.find(p);
      if (it == live_.end()) std::abort();  // not ours: a double free or a foreign pointer
      size = it->second;
      live_.erase(it);
      if (cached_ + size <= limit_) {
        free_.emplace(size, p);
        cached_ += size;
        return;
      }
      mapped_ -= size;
    }
    munmap(p, size);
  }

  // Unmaps every cached free block (live blocks are untouched).
  void trim() {
    std::multimap<size_t, void*> drop;
    {
      std::lock_guard<std::mutex> lock(mu_);
      drop.swap(free_);
      for (auto& [size, p] : drop) mapped_ -= size;
      cached_ = 0;
    }
    for (auto& [size, p] : drop) munmap(p, size);
  }

  struct Stats {
    size_t mapped_bytes, cached_bytes, hits, misses;
  };
  Stats stats() {
    std::lock_guard<std::mutex> lock(mu_);
    return {mapped_, cached_, hits_, misses_};
  }
  size_t limit() const { return limit_; }

 private:
  BlockCache() {
    if (const char* e = std::getenv("MESHGRAD_CACHE_MB")) {
      char* end = nullptr;
      unsigned long long mb = std::strtoull(e, &end, 10);
      if (end != e && *end == '\0') limit_ = size_t(mb) << 20;
    }
  }

  static size_t round_up(size_t bytes) { return (bytes + kGranule - 1) / kGranule * kGranule; }

  // mmap a little more than asked and cut the ends off, so the block starts on a huge-page boundary.
  static void* map_block(size_t size) {
    const size_t span = size + kGranule;
    void* raw = mmap(nullptr, span, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (raw == MAP_FAILED) return nullptr;
    const uintptr_t base = reinterpret_cast<uintptr_t>(raw);
    const uintptr_t aligned = (base + kGranule - 1) / kGranule * kGranule;
    if (aligned > base) munmap(raw, aligned - base);
    const size_t tail = (base + span) - (aligned + size);
    if (tail) munmap(reinterpret_cast<void*>(aligned + size), tail);
    void* p = reinterpret_cast<void*>(aligned);
#ifdef MADV_HUGEPAGE
    madvise(p, size, MADV_HUGEPAGE);  // advisory: ignored where THP is off
#endif
    return p;
  }

  std::mutex mu_;
  std::multimap<size_t, void*> free_;
  std::map<void*, size_t> live_;
  size_t limit_ = size_t(8192) << 20;
  size_t cached_ = 0, mapped_ = 0, hits_ = 0, misses_ = 0;
};

}  // namespace mg::ag
