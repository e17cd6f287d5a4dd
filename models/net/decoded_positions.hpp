#pragma once
// Normalised features -> vertex positions, as a differentiable op: the inverse of the min–max map
// (x = x̂ · scale + centre, data::Normalisation::scale / centre), then, for DR features, the DR
// decode (mesh::dr_decode_positions, centred on the reference centroid; plain, or with refinement
// steps and the plain decode's gradient); Euclidean features are the positions themselves. The
// one path of every loss on vertices: the stages' "vertex_loss" (docs/model.md "Vertex loss"; the
// plain decode) and codes fitted to a mesh's vertices (eval --fit-loss vertices; the decode every
// output gets, docs/evaluation.md "Fitted codes").
#include <memory>
#include <utility>
#include <vector>

#include "autograd/base/error.hpp"
#include "autograd/ops_elementwise.hpp"
#include "autograd/ops_loss.hpp"
#include "mesh/dr_decode_op.hpp"

namespace mg::model {

template <typename T>
class DecodedPositions {
 public:
  // decoder: the reference's DR decoder, or null for Euclidean features. scale, centre: V·d each.
  // refinement_steps: the decode's refinement steps (mesh::DecodeOptions::iterations).
  DecodedPositions(std::shared_ptr<const mesh::DrDecoder> decoder, std::vector<T> scale, std::vector<T> centre,
                   int refinement_steps = 0)
      : decoder_(std::move(decoder)),
        scale_(std::move(scale)),
        centre_(std::move(centre)),
        refinement_steps_(refinement_steps) {
    if (scale_.empty() || scale_.size() != centre_.size())
      throw Error(msg("DecodedPositions: scale and centre of ", scale_.size(), " and ", centre_.size(),
                      " values, expected the same non-zero count (V·d)"));
    if (decoder_ && scale_.size() != size_t(decoder_->n_vertices()) * size_t(mesh::kDrDims))
      throw Error(msg("DecodedPositions: ", scale_.size(), " normalisation values for a DR decoder of ",
                      decoder_->n_vertices(), " vertices, expected V·9"));
  }

  // G_hat [B, V, d] (normalised) -> [B, V, 3].
  ag::Var<T> operator()(const ag::Var<T>& G_hat) const {
    const ag::Shape& s = G_hat.shape();
    const int64_t n = int64_t(scale_.size());
    if (s.size() != 3 || s[1] * s[2] != n)
      throw Error(msg("DecodedPositions: features of shape ", ag::shape_str(s), ", expected [B, V, d] with V·d = ", n));
    auto raw = ag::add(ag::mul(G_hat, ag::constant(tiled(scale_, s))), ag::constant(tiled(centre_, s)));
    return decoder_ ? mesh::dr_decode_positions<T>(decoder_, raw, refinement_steps_) : raw;
  }
  ag::Tensor<T> operator()(const ag::Tensor<T>& G) const {  // no tape
    ag::NoGrad ng;
    return (*this)(ag::constant(G)).value();
  }

  // mean |p(pred) − p(target)| over every coordinate (mm for millimetre data); the target's
  // positions carry no gradient.
  ag::Var<T> l1(const ag::Var<T>& pred, const ag::Tensor<T>& target) const {
    return ag::l1_loss((*this)(pred), ag::constant((*this)(target)));
  }

 private:
  // v repeated over the batch: [B, V, d].
  static ag::Tensor<T> tiled(const std::vector<T>& v, const ag::Shape& s) {
    ag::Tensor<T> t(s);
    for (int64_t b = 0; b < s[0]; ++b) std::copy(v.begin(), v.end(), t.data() + b * int64_t(v.size()));
    return t;
  }

  std::shared_ptr<const mesh::DrDecoder> decoder_;
  std::vector<T> scale_, centre_;
  int refinement_steps_;
};

}  // namespace mg::model
