#pragma once
// The pieces of one training stage that train.cpp strings together: the sample lists (which
// prepared meshes / augmented identities a stage steps over and validates on), batch packing,
// and the validation terms in normalised and un-normalised units.
#include <map>
#include <string>
#include <vector>

#include "layers/dist/comm.hpp"
#include "models/net/dr_net.hpp"
#include "models/train/feature_source.hpp"

namespace mg::model {

// A training sample: a prepared mesh (its triplet) or an augmented identity. An augmented
// identity is shown as a neutral face (G = G_id) or, with `expression` ≥ 0, with that training
// mesh's expression added in feature space: G = G_aug + G_exp(expression) − Ḡ, target G_id = G_aug
// (DR offsets add; docs/model.md "Identity stage").
struct Sample {
  bool augmented = false;
  int index = 0;            // mesh index, or augmented index
  int expression = -1;      // augmented only: the prepared training mesh whose expression is added
  bool own_offset = false;  // with it, that mesh's offset from its own neutral, else M_exp − Ḡ
};

struct StageSamples {
  std::vector<Sample> train, validation;
};

// train: the training meshes of the non-validation identities (+ the augmented identities when
// `augmented`, i.e. the stage is listed in train.augmented); validation: every training mesh of the
// validation identities or of the validation expressions (model::ValidationSplit).
StageSamples stage_samples(const data::PreparedData& prep, const std::vector<int>& validation_ids, bool augmented,
                           const std::vector<int>& validation_expressions = {});

// The epoch's expression for every augmented sample: a uniformly drawn non-augmented sample of
// `samples` (a training mesh, so expressions come in the training data's proportions). Draws only
// from rng, one per augmented sample in list order. own_offset: pack_batch adds the mesh's own
// offset from its identity's neutral instead of its expression target's offset from the mean face.
std::vector<Sample> with_augmented_expressions(std::vector<Sample> samples, ag::Rng& rng, bool own_offset = false);

// The order an epoch steps over n samples: 0 .. n-1 shuffled (Fisher–Yates) with draws from rng
// only, so epoch e's order depends on its own generator and not on the epochs before it.
std::vector<size_t> epoch_order(size_t n, ag::Rng& rng);

// Fills b.G, b.G_id, b.G_exp [n, V, d] with samples[order[first .. first+n)]: the one batching path
// of training and validation, and the one place the augmented-identity rule is written (Sample).
void pack_batch(const FeatureSource& src, const std::vector<Sample>& samples, const std::vector<size_t>& order,
                size_t first, size_t n, Batch<float>& b);

// Ḡ repeated n times: [n, V, d].
ag::Tensor<float> mean_face_batch(const FeatureSource& src, int64_t n);

// The stage's terms on samples, decoded from mu (no sampling, no KL): "L_id", "L_exp", "L_rec",
// "L_dis" as the stage uses them, each also as "<term>_units" (mean |difference| × per-feature scale,
// i.e. in DR units or millimetres), and "objective" (the sum the stage selects "best" on: of the
// plain terms, or of the _units terms when the net's losses are in raw units). With the stage's
// vertex_loss > 0 also "L_vertices" (the training term, mm), added to the objective with its weight.
// With several ranks each takes its contiguous part of samples and the sums are added in rank order.
std::map<std::string, double> validation_terms(const DrNet<float>& net, Stage stage, const FeatureSource& src,
                                               const std::vector<Sample>& samples, int batch,
                                               nn::dist::Comm& comm = nn::dist::Comm::world());

}  // namespace mg::model
