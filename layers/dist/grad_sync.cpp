#include "layers/dist/grad_sync.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace mg::nn::dist {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Tags 0 .. 32766 are valid under every MPI (MPI_TAG_UB is at least 32767).
constexpr size_t kMaxBuckets = 32767;

}  // namespace

std::vector<int64_t> shard_offsets(int64_t size, int ranks, int64_t align) {
  if (ranks < 1 || size < 0 || align < 1)
    throw Error(msg("shard_offsets: ", ranks, " ranks over ", size, " elements (align ", align, ")"));
  std::vector<int64_t> off(size_t(ranks) + 1);
  for (int r = 0; r < ranks; ++r) off[size_t(r)] = size * r / ranks / align * align;
  off[size_t(ranks)] = size;
  return off;
}

GradSync::GradSync(ParamStore<float> store, Comm& comm, int64_t bucket_bytes) : store_(std::move(store)), comm_(comm) {
  store_.allocate();
  offsets_ = dist::shard_offsets(store_.arena_size(), comm_.size());
  const auto& es = store_.entries();
  for (size_t i = 0; i < es.size(); ++i) entry_of_[es[i].var.ptr().get()] = i;
  const int64_t cap = std::max<int64_t>(bucket_bytes / int64_t(sizeof(float)), 1);
  for (size_t i = 0; i < es.size();) {
    Bucket b;
    b.first_entry = i;
    b.begin = es[i].offset;
    int64_t n = 0;
    while (i < es.size() && (n == 0 || n + es[i].numel <= cap)) n += es[i++].numel;
    b.end_entry = i;
    b.end = i < es.size() ? es[i].offset : store_.arena_size();
    buckets_.push_back(b);
  }
  if (buckets_.size() > kMaxBuckets)
    throw Error(msg("GradSync: ", buckets_.size(), " buckets exceed MPI's tag range; use buckets larger than ",
                    bucket_bytes, " bytes"));
  const int64_t mine = shard_end() - shard_begin();
  recv_.resize(size_t(comm_.size()));
  for (int r = 0; r < comm_.size(); ++r)
    if (r != comm_.rank()) recv_[size_t(r)].assign(size_t(mine), 0.0f);
  hook_ = [this](size_t k) {
    while (next_ < send_order_.size() && buckets_[send_order_[next_]].final_after >= k) {
      send(buckets_[send_order_[next_]], send_order_[next_]);
      ++next_;
      ++stats_.buckets_before_end;
    }
    comm_.progress();
  };
}

void GradSync::set_active(const std::vector<bool>& entries) {
  if (entries.size() != store_.entries().size())
    throw Error(msg("GradSync: ", entries.size(), " activity flags for ", store_.entries().size(), " parameters"));
  for (Bucket& b : buckets_) {
    b.active = false;
    for (size_t i = b.first_entry; i < b.end_entry; ++i) b.active = b.active || entries[i];
  }
}

void GradSync::set_active(const Adam<float>& adam) {
  std::vector<bool> on(store_.entries().size());
  for (size_t i = 0; i < on.size(); ++i) on[i] = adam.trainable(i);
  set_active(on);
}

int64_t GradSync::active_elements() const {
  int64_t n = 0;
  for (const Bucket& b : buckets_)
    if (b.active) n += b.end - b.begin;
  return n;
}

void GradSync::begin(double weight) {
  const auto& es = store_.entries();
  weight_ = float(weight);
  bad_entry_ = SIZE_MAX;
  next_ = 0;
  stats_ = SyncStats{};
  bytes_at_begin_ = comm_.bytes_sent();  // the hook's sends count too
  // The first tape node that reads each parameter: once backward is past it, the gradient is final.
  std::vector<size_t> first_reader(es.size(), SIZE_MAX);
  const auto& tape = ag::tape<float>();
  for (size_t k = 0; k < tape.size(); ++k)
    for (const auto& in : tape[k]->inputs) {
      auto it = entry_of_.find(in.get());
      if (it != entry_of_.end() && first_reader[it->second] == SIZE_MAX) first_reader[it->second] = k;
    }
  send_order_.clear();
  for (size_t b = 0; b < buckets_.size(); ++b) {
    Bucket& bk = buckets_[b];
    bk.final_after = SIZE_MAX;  // no reader on the tape: final already
    for (size_t i = bk.first_entry; i < bk.end_entry; ++i) bk.final_after = std::min(bk.final_after, first_reader[i]);
    send_order_.push_back(b);
  }
  std::stable_sort(send_order_.begin(), send_order_.end(),
                   [&](size_t a, size_t b) { return buckets_[a].final_after > buckets_[b].final_after; });
  const int me = comm_.rank();
  const int64_t lo = shard_begin(), hi = shard_end();
  for (int r = 0; r < comm_.size(); ++r) {
    if (r == me) continue;
    for (size_t b = 0; b < buckets_.size(); ++b) {
      if (!buckets_[b].active) continue;
      const int64_t a = std::max(buckets_[b].begin, lo), z = std::min(buckets_[b].end, hi);
      if (a < z) comm_.post_recv(recv_[size_t(r)].data() + (a - lo), z - a, r, int(b));
    }
  }
}

void GradSync::send(Bucket& b, size_t index) {
  float* g = store_.grads();
  const auto& es = store_.entries();
  // This rank's w_r g_r, and the first parameter whose local gradient is not finite.
  for (size_t i = b.first_entry; i < b.end_entry && i < bad_entry_; ++i) {
    const float* p = g + es[i].offset;
    for (int64_t j = 0; j < es[i].numel; ++j)
      if (!std::isfinite(p[j])) {
        bad_entry_ = i;
        break;
      }
  }
  if (!b.active) return;  // checked, but a frozen parameter's gradient stays local
  if (weight_ != 1.0f)
    for (int64_t j = b.begin; j < b.end; ++j) g[j] *= weight_;
  const int me = comm_.rank();
  for (int k = 0; k < comm_.size(); ++k) {
    if (k == me) continue;
    const int64_t a = std::max(b.begin, offsets_[size_t(k)]), z = std::min(b.end, offsets_[size_t(k) + 1]);
    if (a < z) comm_.post_send(g + a, z - a, k, int(index));
  }
}

std::string GradSync::reduce() {
  for (; next_ < send_order_.size(); ++next_) send(buckets_[send_order_[next_]], send_order_[next_]);
  const auto t = Clock::now();
  comm_.wait_all();
  // Σ_r w_r g_r over this rank's shard, ranks in order 0, 1, ..., N-1 (a fixed order: the same
  // bits in every run, whatever order the pieces arrived in).
  float* g = store_.grads();
  const int me = comm_.rank(), N = comm_.size();
  const int64_t lo = shard_begin(), hi = shard_end();
  std::vector<const float*> src(static_cast<size_t>(N));
  for (int r = 0; r < N; ++r) src[size_t(r)] = r == me ? g + lo : recv_[size_t(r)].data();
  for (const Bucket& b : buckets_) {
    const int64_t a = std::max(b.begin, lo), z = std::min(b.end, hi);
    if (!b.active || a >= z) continue;
#pragma omp parallel for schedule(static) if (z - a > 32768)
    for (int64_t j = a - lo; j < z - lo; ++j) {
      float acc = src[0][j];
      for (int r = 1; r < N; ++r) acc += src[size_t(r)][j];
      g[lo + j] = acc;
    }
  }
  stats_.reduce_wait_seconds += since(t);
  stats_.bytes_sent = comm_.bytes_sent() - bytes_at_begin_;
  return bad_entry_ == SIZE_MAX ? std::string() : store_.entries()[bad_entry_].name;
}

void GradSync::allgather_grads() { allgather(store_.grads()); }
void GradSync::allgather_values() { allgather(store_.values()); }

void GradSync::allgather(float* arena) {
  const auto t = Clock::now();
  // One collective per run of consecutive active buckets, each rank's part of it its shard.
  for (size_t b = 0; b < buckets_.size();) {
    if (!buckets_[b].active) {
      ++b;
      continue;
    }
    const int64_t a = buckets_[b].begin;
    while (b < buckets_.size() && buckets_[b].active) ++b;
    const int64_t z = buckets_[b - 1].end;
    std::vector<int64_t> off(offsets_.size());
    for (size_t r = 0; r < off.size(); ++r) off[r] = std::min(std::max(offsets_[r], a), z) - a;
    comm_.allgather_segments(arena + a, off);
  }
  stats_.gather_seconds += since(t);
  stats_.bytes_sent = comm_.bytes_sent() - bytes_at_begin_;
}

// Both rules' state is per element, so a shard is a segment of m (and, for Adam, of v); SGD has no
// v to move. The rule is the shard's on every rank; the root's whole optimiser must share it.
namespace {
void check_same_rule(const char* what, const Adam<float>& whole, const Adam<float>& shard) {
  if (whole.rule() != shard.rule())
    throw Error(msg(what, ": the whole optimiser is ", optimizer_rule_name(whole.rule()), ", the shard ",
                    optimizer_rule_name(shard.rule())));
}
}  // namespace

void gather_adam(const Adam<float>& shard, Adam<float>* whole, Comm& comm, const std::vector<int64_t>& offsets,
                 int root) {
  const bool has_v = shard.rule() == OptimizerRule::Adam;
  if (comm.rank() == root) {
    if (!whole) throw Error("gather_adam: the root needs a whole optimiser to gather into");
    check_same_rule("gather_adam", *whole, shard);
    const int64_t lo = offsets[size_t(root)], n = offsets[size_t(root) + 1] - lo;
    std::copy(shard.m().data(), shard.m().data() + n, whole->m().data() + lo);
    if (has_v) std::copy(shard.v().data(), shard.v().data() + n, whole->v().data() + lo);
    whole->steps() = shard.steps();  // the same on every rank
    comm.gather_segments(whole->m().data(), offsets, root);
    if (has_v) comm.gather_segments(whole->v().data(), offsets, root);
  } else {
    comm.gather_segments(const_cast<float*>(shard.m().data()), offsets, root);
    if (has_v) comm.gather_segments(const_cast<float*>(shard.v().data()), offsets, root);
  }
}

void scatter_adam(Adam<float>* whole, Adam<float>& shard, Comm& comm, const std::vector<int64_t>& offsets, int root) {
  const bool has_v = shard.rule() == OptimizerRule::Adam;
  if (comm.rank() == root) {
    if (!whole) throw Error("scatter_adam: the root needs the whole optimiser to scatter from");
    check_same_rule("scatter_adam", *whole, shard);
    comm.scatter_segments(whole->m().data(), offsets, root);
    if (has_v) comm.scatter_segments(whole->v().data(), offsets, root);
    const int64_t lo = offsets[size_t(root)], n = offsets[size_t(root) + 1] - lo;
    std::copy(whole->m().data() + lo, whole->m().data() + lo + n, shard.m().data());
    if (has_v) std::copy(whole->v().data() + lo, whole->v().data() + lo + n, shard.v().data());
    shard.steps() = whole->steps();
  } else {
    comm.scatter_segments(shard.m().data(), offsets, root);
    if (has_v) comm.scatter_segments(shard.v().data(), offsets, root);
  }
  comm.broadcast(shard.steps().data(), int64_t(shard.steps().size() * sizeof(int64_t)), root);
}

}  // namespace mg::nn::dist
