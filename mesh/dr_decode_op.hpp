#pragma once
// The plain DR decode as a differentiable op: features [B, V, 9] (un-normalised DR, as dr_encode
// returns) -> positions [B, V, 3] (centred on the reference centroid), each batch element decoded
// by DrDecoder::decode with 0 refinement steps; backward is DrDecoder::plain_decode_vjp. Computes
// in double whatever T is. For losses on the decoded mesh (fitting codes to a mesh's vertices).
#include <memory>

#include "autograd/tape.hpp"
#include "mesh/dr_decode.hpp"

namespace mg::mesh {

template <typename T>
ag::Var<T> dr_decode_positions(std::shared_ptr<const DrDecoder> dec, const ag::Var<T>& features) {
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
  DecodeOptions plain;
  plain.iterations = 0;
  for (int64_t b = 0; b < B; ++b) {
    const Vertices P = dec->decode(row_block(features.value().data() + b * V * kDrDims), plain);
    Eigen::Map<Rows3>(out.data() + b * V * 3, V, 3) = P.cast<T>();
  }
  ag::BackwardFn<T> backward = [dec, x = features.value(), V, B, row_block](
                                   const ag::Tensor<T>& g, const std::vector<ag::Tensor<T>*>& grad_in) {
    if (!grad_in[0]) return;
    for (int64_t b = 0; b < B; ++b) {
      const Vertices dP = Eigen::Map<const Rows3>(g.data() + b * V * 3, V, 3).template cast<double>();
      const Features d = dec->plain_decode_vjp(row_block(x.data() + b * V * kDrDims), dP);
      Eigen::Map<Rows9>(grad_in[0]->data() + b * V * kDrDims, V, kDrDims) += d.cast<T>();
    }
  };
  return ag::record<T>("dr_decode_positions", std::move(out), {features}, std::move(backward));
}

}  // namespace mg::mesh
