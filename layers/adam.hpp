#pragma once
// Adam (Kingma & Ba 2015) over a ParamStore, with parameter groups and the step-decay schedule of
// the paper's §3.3 (lr 1e-4, x 0.6 every 10 epochs; docs/model.md, "Stages").
//
// Per parameter p with gradient g (weight decay wd as an L2 term, g <- g + wd p, like torch.optim.Adam):
//   m <- b1 m + (1 - b1) g,   v <- b2 v + (1 - b2) g^2,   t <- t + 1
//   p <- p - lr * (m / (1 - b1^t)) / (sqrt(v / (1 - b2^t)) + eps)
// m and v are arenas laid out like the store's value arena. The step count t is kept PER PARAMETER:
// a module frozen for some stages (set_trainable(prefix, false)) is neither updated nor counted, so
// when it is unfrozen its bias correction starts afresh, exactly as a new optimiser for that stage.
//
// Sharded (ZeRO stage 1, docs/scale-out.md): an Adam given the arena range [shard_begin, shard_end)
// holds m and v for that range only and updates only the parameters' elements in it; the step
// counts stay per parameter and advance for every trainable one, so all ranks agree on them.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "layers/param_store.hpp"

namespace mg::nn {

struct AdamConfig {
  double lr = 1e-4;
  double beta1 = 0.9, beta2 = 0.999, eps = 1e-8;
  double weight_decay = 0.0;
};

// lr(epoch) = base_lr * gamma^floor(epoch / every), epochs counted from 0 (epochs 0..every-1 use base_lr).
struct StepDecay {
  double base_lr = 1e-4, gamma = 0.6;
  int64_t every = 10;
  double lr(int64_t epoch) const {
    if (epoch < 0 || every <= 0)
      throw Error(msg("StepDecay: epoch ", epoch, " / every ", every, " must be >= 0 / > 0"));
    return base_lr * std::pow(gamma, double(epoch / every));
  }
};

template <typename T>
class Adam {
 public:
  // The store is a shared handle: Adam keeps its own copy of it.
  // shard_end < 0: the whole arena.
  Adam(ParamStore<T> store, AdamConfig cfg, int64_t shard_begin = 0, int64_t shard_end = -1)
      : store_(std::move(store)), cfg_(cfg) {
    store_.allocate();
    shard_begin_ = shard_begin;
    shard_end_ = shard_end < 0 ? store_.arena_size() : shard_end;
    if (shard_begin_ < 0 || shard_begin_ > shard_end_ || shard_end_ > store_.arena_size())
      throw Error(
          msg("Adam: shard [", shard_begin, ", ", shard_end, ") is not inside the arena of ", store_.arena_size()));
    const int64_t n = shard_end_ - shard_begin_;
    m_ = Tensor<T>(Shape{n});
    v_ = Tensor<T>(Shape{n});
    steps_.assign(store_.entries().size(), 0);
    trainable_.assign(store_.entries().size(), true);
    weight_decay_.assign(store_.entries().size(), cfg_.weight_decay);
  }

  // Parameter groups by name prefix ("id.enc." freezes the identity encoder); returns how many matched.
  size_t set_trainable(const std::string& prefix, bool on) {
    return for_prefix(prefix, [&](size_t i) { trainable_[i] = on; });
  }
  bool trainable(size_t index) const { return trainable_.at(index); }

  // Weight decay of a parameter group by name prefix (per-module L2, e.g. "id." 1e-5, "exp." 1e-6);
  // returns how many matched. The constructor gives every parameter AdamConfig::weight_decay.
  size_t set_weight_decay(const std::string& prefix, double wd) {
    return for_prefix(prefix, [&](size_t i) { weight_decay_[i] = wd; });
  }
  double weight_decay(size_t index) const { return weight_decay_.at(index); }

  void set_lr(double lr) { cfg_.lr = lr; }
  double lr() const { return cfg_.lr; }
  const AdamConfig& config() const { return cfg_; }

  // One update of every trainable parameter (of its elements in the shard) from its gradient in
  // the store's grad arena.
  void step() {
    T* p = store_.values();
    const T* g = store_.grads();
    const auto& es = store_.entries();
    for (size_t i = 0; i < es.size(); ++i) {
      if (!trainable_[i]) continue;
      const int64_t t = ++steps_[i];
      const double bc1 = 1.0 - std::pow(cfg_.beta1, double(t)), bc2 = 1.0 - std::pow(cfg_.beta2, double(t));
      const T b1 = T(cfg_.beta1), b2 = T(cfg_.beta2), wd = T(weight_decay_[i]), eps = T(cfg_.eps);
      const T step_size = T(cfg_.lr / bc1), inv_sqrt_bc2 = T(1.0 / std::sqrt(bc2));
      const int64_t off = std::max(es[i].offset, shard_begin_),
                    n = std::min(es[i].offset + es[i].numel, shard_end_) - off;
      if (n <= 0) continue;
      T *pp = p + off, *mm = m_.data() + (off - shard_begin_), *vv = v_.data() + (off - shard_begin_);
      const T* gg = g + off;
#pragma omp parallel for simd schedule(static) if (n > 32768)
      for (int64_t j = 0; j < n; ++j) {
        const T gj = gg[j] + wd * pp[j];
        mm[j] = b1 * mm[j] + (T(1) - b1) * gj;
        vv[j] = b2 * vv[j] + (T(1) - b2) * gj * gj;
        pp[j] -= step_size * mm[j] / (std::sqrt(vv[j]) * inv_sqrt_bc2 + eps);
      }
    }
  }

  // The arena range whose m and v this optimiser holds; sharded() when it is not the whole arena.
  int64_t shard_begin() const { return shard_begin_; }
  int64_t shard_end() const { return shard_end_; }
  bool sharded() const { return shard_begin_ != 0 || shard_end_ != store_.arena_size(); }

  // State, laid out like the store's arena range [shard_begin, shard_end) (for checkpoints).
  Tensor<T>& m() { return m_; }
  Tensor<T>& v() { return v_; }
  const Tensor<T>& m() const { return m_; }
  const Tensor<T>& v() const { return v_; }
  std::vector<int64_t>& steps() { return steps_; }
  const std::vector<int64_t>& steps() const { return steps_; }
  ParamStore<T>& store() { return store_; }
  const ParamStore<T>& store() const { return store_; }

 private:
  // f(i) for every parameter whose name starts with prefix; throws when none does.
  template <typename F>
  size_t for_prefix(const std::string& prefix, F f) {
    size_t count = 0;
    const auto& es = store_.entries();
    for (size_t i = 0; i < es.size(); ++i)
      if (es[i].name.compare(0, prefix.size(), prefix) == 0) {
        f(i);
        ++count;
      }
    if (count == 0) throw Error(msg("Adam: no parameter name starts with '", prefix, "'"));
    return count;
  }

  ParamStore<T> store_;
  AdamConfig cfg_;
  int64_t shard_begin_ = 0, shard_end_ = 0;
  Tensor<T> m_, v_;
  std::vector<int64_t> steps_;
  std::vector<bool> trainable_;
  std::vector<double> weight_decay_;
};

}  // namespace mg::nn
