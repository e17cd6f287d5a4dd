#pragma once
// Linear (dense) layer: y = x W + b on Eigen GEMM, through the engine's matmul and add_bias.
//   x [N, in] (or [B, ..., in]: flattened to rows and back), W [in, out], b [out], y [N, out].
#include <string>

#include "layers/init.hpp"
#include "layers/param_store.hpp"

namespace mg::nn {

template <typename T>
class Linear {
 public:
  Linear() = default;
  Linear(ParamStore<T>& store, const std::string& name, int64_t in, int64_t out, ag::Rng& rng, bool bias = true)
      : in_(in), out_(out) {
    if (in <= 0 || out <= 0) throw Error(msg(name, ": Linear sizes in ", in, ", out ", out, " must be positive"));
    weight_ = store.add(name + ".weight", glorot_uniform<T>({in, out}, in, out, rng));
    if (bias) bias_ = store.add(name + ".bias", zeros<T>({out}));
  }

  Var<T> operator()(const Var<T>& x) const {
    const Shape& s = x.shape();
    if (s.empty() || s.back() != in_)
      throw Error(msg("Linear: input shape ", ag::shape_str(s), " does not end in ", in_, " features"));
    const bool flat = s.size() == 2;
    Var<T> rows = flat ? x : ag::reshape(x, {-1, in_});
    Var<T> y = ag::matmul(rows, weight_.var());
    if (bias_.defined()) y = ag::add_bias(y, bias_.var());
    if (flat) return y;
    Shape out = s;
    out.back() = out_;
    return ag::reshape(y, out);
  }

  int64_t in() const { return in_; }
  int64_t out() const { return out_; }
  const Param<T>& weight() const { return weight_; }
  const Param<T>& bias() const { return bias_; }

 private:
  int64_t in_ = 0, out_ = 0;
  Param<T> weight_, bias_;
};

}  // namespace mg::nn
