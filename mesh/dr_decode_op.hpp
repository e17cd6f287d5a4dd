#pragma once
// The DR decode as a differentiable op: features [B, V, 9] (un-normalised DR, as dr_encode returns)
// -> positions [B, V, 3] (centred on the reference centroid), each batch element decoded by
// DrDecoder::decode with `refinement_steps` refinement steps (0: the plain decode); backward is
// DrDecoder::plain_decode_vjp, the plain decode's exact gradient. With refinement steps the
// backward holds the refinement's correction (refined − plain positions) constant, a deferred
// correction: a loss through it is measured on the refined mesh, the one every other output is
// decoded to, and descends along the plain decode's Jacobian (docs/dr.md, "Gradient of the
// decode"). Computes in double whatever T is. For losses on the decoded mesh (fitting codes to a
// mesh's vertices, the training stages' vertex loss). A batch element with a NaN or Inf feature
// decodes to NaN positions (and a NaN gradient), as every other op propagates them, so that a loss
// through it is non-finite and the trainer's on_nonfinite rule applies instead of the decoder's
// own error.
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <vector>

#include "autograd/tape.hpp"
#include "mesh/dr_decode.hpp"

namespace mg::mesh {

template <typename T>
ag::Var<T> dr_decode_positions(std::shared_ptr<const DrDecoder> dec, const ag::Var<T>& features,
                               int refinement_steps = 0) {
  const ag::Shape& s = features.shape();
  const int64_t V = dec->n_vertices();
  if (s.size() != 3 || s[1] != V || s[2] != kDrDims)
    throw Error(
        msg("dr_decode_positions: features of shape ", ag::shape_str(s), ", expected [B, ", V, ", ", kDrDims, "]"));
  const int64_t B = s[0];
  using Rows9 = Eigen::Matrix<T, Eigen::Dynamic, kDrDims, Eigen::RowMajor>;
  using Rows3 = Eigen::Matrix<T, Eigen::Dynamic, 3, Eigen::RowMajor>;
  auto row_block = [V](const T* p) {  // one batch element as #V by 9 doubles
    return Features(Eigen::Map<const Rows9>(p, V, kDrDims).template cast<double>());
  };
  ag::Tensor<T> out({B, V, 3});
  if (refinement_steps < 0)
    throw Error(msg("dr_decode_positions: ", refinement_steps, " refinement steps, expected 0 or more"));
  DecodeOptions opt;
  opt.iterations = refinement_steps;
  std::vector<bool> finite(size_t(B), true);  // per batch element, for the backward too
  for (int64_t b = 0; b < B; ++b) {
    const T* x = features.value().data() + b * V * kDrDims;
    finite[size_t(b)] = std::all_of(x, x + V * kDrDims, [](T v) { return std::isfinite(v); });
    if (!finite[size_t(b)]) {
      std::fill(out.data() + b * V * 3, out.data() + (b + 1) * V * 3, std::numeric_limits<T>::quiet_NaN());
      continue;
    }
    const Vertices P = dec->decode(row_block(x), opt);
    Eigen::Map<Rows3>(out.data() + b * V * 3, V, 3) = P.cast<T>();
  }
  ag::BackwardFn<T> backward = [dec, x = features.value(), V, B, row_block, finite](
                                   const ag::Tensor<T>& g, const std::vector<ag::Tensor<T>*>& grad_in) {
    if (!grad_in[0]) return;
    for (int64_t b = 0; b < B; ++b) {
      if (!finite[size_t(b)]) {
        T* d = grad_in[0]->data() + b * V * kDrDims;
        std::fill(d, d + V * kDrDims, std::numeric_limits<T>::quiet_NaN());
        continue;
      }
      const Vertices dP = Eigen::Map<const Rows3>(g.data() + b * V * 3, V, 3).template cast<double>();
      const Features d = dec->plain_decode_vjp(row_block(x.data() + b * V * kDrDims), dP);
      Eigen::Map<Rows9>(grad_in[0]->data() + b * V * kDrDims, V, kDrDims) += d.cast<T>();
    }
  };
  return ag::record<T>("dr_decode_positions", std::move(out), {features}, std::move(backward));
}

}  // namespace mg::mesh
