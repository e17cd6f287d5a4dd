#pragma once
// The FaceWareHouse layout (docs/data.md): ROOT/Tester_{i}/Blendshape/shape_{j}.obj, i = 1..N,
// j = 0..E−1, shape_0 the neutral. N is the number of Tester_* folders (they must be numbered
// 1..N without gaps); E is one more than the largest j found in any of them, and every tester
// must have every shape_j (a missing one is an error naming its path).
#include <string>

#include "models/data/dataset.hpp"

namespace mg::data {

// Items are the N × E grid, k = i·E + j, identity_mesh[i] = i·E (shape_0). Errors (mg::Error)
// name the file: a missing folder or shape, a corrupt OBJ, a mesh whose topology differs from
// Tester_1/shape_0 (both names).
FaceDataset read_fwh(const std::string& root, const DatasetOptions& options = {});

}  // namespace mg::data
