#pragma once
// Data-parallel gradient averaging over a ParamStore's one gradient arena (docs/scale-out.md).
//
// The arena is cut two ways. Shards: one contiguous range per rank, 64-byte aligned; rank k owns
// shard k of the reduced gradient (and, with a sharded optimiser, of Adam's m and v). Buckets:
// contiguous runs of whole parameters of about `bucket_bytes`, the unit that is sent as soon as
// backward has finished with it (like PyTorch DDP's buckets): begin() reads the tape to find, for
// each bucket, the node after which its gradients are final, and the backward hook then sends
// bucket ∩ shard k to rank k while the walk goes on.
//
// Only the buckets that hold a trainable parameter move (set_active): a stage that trains one
// module leaves the frozen ones' gradients local, and the gathers skip them too.
//
// reduce() waits for the pieces and sums them in rank order, g = Σ_r w_r g_r with w_r = (this
// rank's samples) / (the global batch's), so the result is the gradient of the global batch's mean
// loss, and the same bits whatever MPI's own algorithms are. allgather_grads() then gives every
// rank the whole reduced gradient (plain data parallelism); with a sharded optimiser each rank
// updates its shard instead and allgather_values() shares the updated parameters (ZeRO stage 1).
#include <cstdint>
#include <functional>
#include <string>
#include <unordered_map>
#include <vector>

#include "layers/dist/comm.hpp"
#include "layers/adam.hpp"
#include "layers/param_store.hpp"

namespace mg::nn::dist {

// N + 1 offsets splitting an arena of `size` elements into N contiguous shards, each starting on a
// multiple of `align` elements (the last one takes the remainder).
std::vector<int64_t> shard_offsets(int64_t size, int ranks, int64_t align = 16);

// What one step's synchronisation moved and waited for (bench/, docs/scale-out.md).
struct SyncStats {
  int64_t buckets_before_end = 0;  // buckets sent while backward was still running
  int64_t bytes_sent = 0;          // this rank, both phases
  double reduce_wait_seconds = 0;  // in reduce(): waiting for pieces, then summing
  double gather_seconds = 0;       // in allgather_grads() / allgather_values()
};

class GradSync {
 public:
  static constexpr int64_t kBucketBytes = int64_t(1) << 20;

  GradSync(ParamStore<float> store, Comm& comm, int64_t bucket_bytes = kBucketBytes);

  int64_t shard_begin() const { return offsets_[size_t(comm_.rank())]; }
  int64_t shard_end() const { return offsets_[size_t(comm_.rank()) + 1]; }
  const std::vector<int64_t>& shard_offsets() const { return offsets_; }
  size_t buckets() const { return buckets_.size(); }
  // Which parameters (by entry index) the step updates; the same on every rank. Default: all.
  void set_active(const std::vector<bool>& entries);
  void set_active(const Adam<float>& adam);  // its trainable parameters
  int64_t active_elements() const;

  // Before backward (after the forward pass, so the tape is complete): `weight` is w_r. Posts the
  // receives of this rank's shard and finds when each bucket is final.
  void begin(double weight);
  // Pass to ag::backward: after node k, sends every bucket that is final.
  const std::function<void(size_t)>& hook() const { return hook_; }
  // After backward, or without one (a rank with no sample in this batch: its gradient is zero):
  // sends what is left, waits, and writes Σ_r w_r g_r into this rank's shard of the grad arena.
  // Returns the first parameter (in arena order) whose gradient on THIS rank held a non-finite
  // value before the reduction, or "".
  std::string reduce();
  void allgather_grads();
  void allgather_values();

  const SyncStats& stats() const { return stats_; }

 private:
  struct Bucket {
    int64_t begin = 0, end = 0;
    size_t first_entry = 0, end_entry = 0;
    size_t final_after = 0;  // tape index after which every gradient in it is final
    bool active = true;      // holds a trainable parameter
  };
  void send(Bucket& b, size_t index);
  void allgather(float* arena);  // every rank's shard of `arena`'s active runs to every rank

  ParamStore<float> store_;
  Comm& comm_;
  std::vector<int64_t> offsets_;
  std::vector<Bucket> buckets_;
  std::unordered_map<const void*, size_t> entry_of_;  // a parameter's tape node -> its entry
  std::vector<std::vector<float>> recv_;              // per source rank: its pieces of this rank's shard
  std::vector<size_t> send_order_;                    // buckets by final_after, latest first
  size_t next_ = 0;                                   // into send_order_
  float weight_ = 1;
  size_t bad_entry_ = SIZE_MAX;
  bool backward_running_ = false;
  std::function<void(size_t)> hook_;
  SyncStats stats_;
  int64_t bytes_at_begin_ = 0;  // comm_.bytes_sent() when the step began
};

// A sharded optimiser's state, whole: every rank's m and v segment (m alone for SGD) into `whole`
// on root (an unsharded optimiser of the same rule over the same store; nullptr elsewhere), for a
// checkpoint that is the same file whatever the rank count; and back, each rank taking its segment
// of `whole` (for --resume). A whole optimiser of another rule is an error (on the root).
void gather_adam(const Adam<float>& shard, Adam<float>* whole, Comm& comm, const std::vector<int64_t>& offsets,
                 int root = 0);
void scatter_adam(Adam<float>* whole, Adam<float>& shard, Comm& comm, const std::vector<int64_t>& offsets,
                  int root = 0);

}  // namespace mg::nn::dist
