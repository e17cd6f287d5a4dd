#pragma once
// The optimiser over a ParamStore: one class for two update rules that share their bookkeeping
// (parameter groups by name prefix, per-parameter weight decay, per-parameter step counts, an
// optional shard of the arena), and the step-decay schedule of the paper's §3.3 (lr 1e-4, x 0.6
// every 10 epochs; docs/model.md, "Stages"). layers/adam.hpp names it Adam / AdamConfig.
//
// Adam (Kingma & Ba 2015), per parameter p with gradient g (weight decay wd as an L2 term,
// g <- g + wd p, like torch.optim.Adam):
//   m <- b1 m + (1 - b1) g,   v <- b2 v + (1 - b2) g^2,   t <- t + 1
//   p <- p - lr * (m / (1 - b1^t)) / (sqrt(v / (1 - b2^t)) + eps)
// SGD with momentum mu, as torch.optim.SGD (dampening 0, no Nesterov), which equals TensorFlow's
// MomentumOptimizer that COMA trained with (its accumulator starts at 0, so its first step is g):
//   g <- g + wd p,   buf <- g on a parameter's first step, else mu buf + g,   t <- t + 1
//   p <- p - lr * buf                (mu = 0: plain gradient descent)
// m (Adam's first moment, or SGD's buffer) and v (Adam only; empty for SGD, which needs no second
// arena) are laid out like the store's value arena. The step count t is kept PER PARAMETER: a
// module frozen for some stages (set_trainable(prefix, false)) is neither updated nor counted, so
// a module frozen from the start begins its bias correction (Adam) or its buffer (SGD) afresh when
// unfrozen, exactly as a new optimiser for that stage.
//
// Sharded (ZeRO stage 1, docs/scale-out.md): an optimiser given the arena range
// [shard_begin, shard_end) holds its state for that range only and updates only the parameters'
// elements in it (both rules' state is per element); the step counts stay per parameter and
// advance for every trainable one, so all ranks agree on them.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "layers/param_store.hpp"

namespace mg::nn {

enum class OptimizerRule { Adam, Sgd };

// "adam" / "sgd": the rule's name in checkpoints' metadata and in messages.
inline const char* optimizer_rule_name(OptimizerRule r) { return r == OptimizerRule::Sgd ? "sgd" : "adam"; }

// Fields in this order: existing code initialises the first five positionally ({lr, b1, b2, eps, wd}).
struct OptimizerConfig {
  double lr = 1e-4;
  double beta1 = 0.9, beta2 = 0.999, eps = 1e-8;  // Adam only
  double weight_decay = 0.0;
  OptimizerRule rule = OptimizerRule::Adam;
  double momentum = 0.9;  // SGD only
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
class Optimizer {
 public:
  // The store is a shared handle: the optimiser keeps its own copy of it.
  // shard_end < 0: the whole arena.
  Optimizer(ParamStore<T> store, OptimizerConfig cfg, int64_t shard_begin = 0, int64_t shard_end = -1)
      : store_(std::move(store)), cfg_(cfg) {
    store_.allocate();
    if (cfg_.rule == OptimizerRule::Sgd && !(cfg_.momentum >= 0 && std::isfinite(cfg_.momentum)))
      throw Error(msg("SGD: momentum ", cfg_.momentum, " must be finite and >= 0"));
    shard_begin_ = shard_begin;
    shard_end_ = shard_end < 0 ? store_.arena_size() : shard_end;
    if (shard_begin_ < 0 || shard_begin_ > shard_end_ || shard_end_ > store_.arena_size())
      throw Error(
          msg(name(), ": shard [", shard_begin, ", ", shard_end, ") is not inside the arena of ", store_.arena_size()));
    const int64_t n = shard_end_ - shard_begin_;
    m_ = Tensor<T>(Shape{n});
    if (cfg_.rule == OptimizerRule::Adam) v_ = Tensor<T>(Shape{n});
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
  // returns how many matched. The constructor gives every parameter OptimizerConfig::weight_decay.
  size_t set_weight_decay(const std::string& prefix, double wd) {
    return for_prefix(prefix, [&](size_t i) { weight_decay_[i] = wd; });
  }
  double weight_decay(size_t index) const { return weight_decay_.at(index); }

  void set_lr(double lr) { cfg_.lr = lr; }
  double lr() const { return cfg_.lr; }
  const OptimizerConfig& config() const { return cfg_; }
  OptimizerRule rule() const { return cfg_.rule; }
  // "Adam" / "SGD", for messages.
  const char* name() const { return cfg_.rule == OptimizerRule::Sgd ? "SGD" : "Adam"; }

  // One update of every trainable parameter (of its elements in the shard) from its gradient in
  // the store's grad arena.
  void step() {
    const auto& es = store_.entries();
    for (size_t i = 0; i < es.size(); ++i) {
      if (!trainable_[i]) continue;
      const int64_t t = ++steps_[i];
      const int64_t off = std::max(es[i].offset, shard_begin_),
                    n = std::min(es[i].offset + es[i].numel, shard_end_) - off;
      if (n <= 0) continue;
      if (cfg_.rule == OptimizerRule::Adam) adam_step(i, t, off, n);
      else sgd_step(i, t, off, n);
    }
  }

  // The arena range whose state this optimiser holds; sharded() when it is not the whole arena.
  int64_t shard_begin() const { return shard_begin_; }
  int64_t shard_end() const { return shard_end_; }
  bool sharded() const { return shard_begin_ != 0 || shard_end_ != store_.arena_size(); }

  // State, laid out like the store's arena range [shard_begin, shard_end) (for checkpoints):
  // m is Adam's first moment or SGD's momentum buffer; v is Adam's second moment (empty for SGD).
  Tensor<T>& m() { return m_; }
  Tensor<T>& v() { return v_; }
  const Tensor<T>& m() const { return m_; }
  const Tensor<T>& v() const { return v_; }
  std::vector<int64_t>& steps() { return steps_; }
  const std::vector<int64_t>& steps() const { return steps_; }
  ParamStore<T>& store() { return store_; }
  const ParamStore<T>& store() const { return store_; }

 private:
  // Parameter i's elements [off, off + n) of the arena, at its step t (already counted).
  void adam_step(size_t i, int64_t t, int64_t off, int64_t n) {
    const double bc1 = 1.0 - std::pow(cfg_.beta1, double(t)), bc2 = 1.0 - std::pow(cfg_.beta2, double(t));
    const T b1 = T(cfg_.beta1), b2 = T(cfg_.beta2), wd = T(weight_decay_[i]), eps = T(cfg_.eps);
    const T step_size = T(cfg_.lr / bc1), inv_sqrt_bc2 = T(1.0 / std::sqrt(bc2));
    T *pp = store_.values() + off, *mm = m_.data() + (off - shard_begin_), *vv = v_.data() + (off - shard_begin_);
    const T* gg = store_.grads() + off;
    ag::OpProfile::add_bytes(7.0 * double(n) * sizeof(T));  // p, g, m, v read; p, m, v written (profile.hpp)
#pragma omp parallel for simd schedule(static) if (n > 32768)
    for (int64_t j = 0; j < n; ++j) {
      const T gj = gg[j] + wd * pp[j];
      mm[j] = b1 * mm[j] + (T(1) - b1) * gj;
      vv[j] = b2 * vv[j] + (T(1) - b2) * gj * gj;
      pp[j] -= step_size * mm[j] / (std::sqrt(vv[j]) * inv_sqrt_bc2 + eps);
    }
  }

  void sgd_step(size_t i, int64_t t, int64_t off, int64_t n) {
    const T wd = T(weight_decay_[i]), mu = T(cfg_.momentum), lr = T(cfg_.lr);
    T *pp = store_.values() + off, *buf = m_.data() + (off - shard_begin_);
    const T* gg = store_.grads() + off;
    // p, g (and from the second step the buffer) read; p and the buffer written (profile.hpp)
    ag::OpProfile::add_bytes((t == 1 ? 4.0 : 5.0) * double(n) * sizeof(T));
    if (t == 1) {  // the buffer starts as the gradient (torch.optim.SGD), not as mu * 0 + g
#pragma omp parallel for simd schedule(static) if (n > 32768)
      for (int64_t j = 0; j < n; ++j) {
        const T gj = gg[j] + wd * pp[j];
        buf[j] = gj;
        pp[j] -= lr * gj;
      }
    } else {
#pragma omp parallel for simd schedule(static) if (n > 32768)
      for (int64_t j = 0; j < n; ++j) {
        const T gj = gg[j] + wd * pp[j];
        buf[j] = mu * buf[j] + gj;
        pp[j] -= lr * buf[j];
      }
    }
  }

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
    if (count == 0) throw Error(msg(name(), ": no parameter name starts with '", prefix, "'"));
    return count;
  }

  ParamStore<T> store_;
  OptimizerConfig cfg_;
  int64_t shard_begin_ = 0, shard_end_ = 0;
  Tensor<T> m_, v_;
  std::vector<int64_t> steps_;
  std::vector<bool> trainable_;
  std::vector<double> weight_decay_;
};

}  // namespace mg::nn
