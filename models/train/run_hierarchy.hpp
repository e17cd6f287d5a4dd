#pragma once
// The coma variant's mesh hierarchy (mesh/sampling.hpp) as a run keeps it: RUN/hierarchy.safetensors,
// written once by train, read by every later use of the run, so that a trained model never meets a
// hierarchy computed differently (docs/model.md "COMA").
#include <memory>
#include <string>

#include "mesh/sampling.hpp"
#include "models/net/model_config.hpp"

namespace mg::model {

// The hierarchy options of a model: its sampling factor, one level per COMA filter width.
inline mesh::SamplingOptions sampling_options(const ModelConfig& m) {
  return {m.sampling_factor, int(m.coma_filters.size())};
}

// RUN/hierarchy.safetensors when it exists, checked against the reference (V, F) and the model's
// sampling options (mg::Error naming the file and what differs); otherwise, with `build`, the
// hierarchy of (V, F) built afresh, or else an mg::Error naming the missing file.
std::shared_ptr<const mesh::MeshHierarchy> run_hierarchy(const std::string& run, const ModelConfig& m,
                                                         const mesh::Vertices& V, const mesh::Faces& F, bool build);

}  // namespace mg::model
