#pragma once
// The part both dataset layouts share: parse every listed mesh file (in parallel), optionally
// decimate them consistently, and require one topology.
#include "models/data/dataset.hpp"

namespace mg::data {

// Fills d.V, d.F, d.original_vertices (and d.kept_vertices when decimating) from d.items[k].file
// (relative to d.root). The first item's mesh defines the topology (and, with
// options.vertices > 0, the decimation that every mesh gets). Errors name the file: unreadable
// or corrupt (the reader's own message), or a topology that differs from the first mesh's
// (both file names and the first difference). With several bad files the lowest item is reported.
void read_dataset_meshes(FaceDataset& d, const DatasetOptions& options);

}  // namespace mg::data
