#pragma once
// The COMA layout (docs/data.md, paper §4.4): ROOT/{subject}/{sequence}/{frame}.ply. COMA has no
// expression labels; as in the paper, a mesh's expression label is its sequence name, and each
// subject's identity mesh M_id is one chosen neutral frame. What the expression target G_exp of
// a COMA mesh is, is decided by `prepare` (docs/data.md, "COMA").
#include <map>
#include <string>
#include <vector>

#include "models/data/dataset.hpp"

namespace mg::data {

struct ComaOptions {
  // subject -> "sequence/frame" (frame with or without ".ply") of that subject's neutral mesh.
  // Default for a subject not listed: the first frame (natural order) of its first sequence.
  std::map<std::string, std::string> neutral;
  int frame_step = 1;  // keep every frame_step-th frame of each sequence (the neutral is always kept)
  // Sequences held out as test (prepare --test-expressions): the default neutral is the first frame
  // of the first sequence NOT among them, and a neutral chosen inside one is refused.
  std::vector<std::string> test_sequences;
};

// Subjects, sequences and frames in natural order (natural_less); identities = subjects,
// expressions = the sorted union of sequence names; identity_mesh[s] = the neutral frame's item.
// Errors name the path: a subject without sequences, a subject missing a sequence that another
// subject has, a sequence without .ply frames, a neutral override that does not exist or names an
// unknown subject, a corrupt PLY, a topology mismatch.
FaceDataset read_coma(const std::string& root, const ComaOptions& coma = {}, const DatasetOptions& options = {});

}  // namespace mg::data
