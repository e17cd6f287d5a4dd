#pragma once
// `meshgrad prepare`: a dataset (fwh or coma layout) -> PREP, everything training and evaluation
// need as .npy arrays plus PREP/manifest.json (format: docs/data.md; reader: models/data/loader.hpp).
// Steps, in order: read (optionally decimating all meshes by one vertex subset), split (docs/data.md),
// reference = mean training neutral, DR of every mesh, expression targets (fwh: mean over
// training identities; coma: residual DR), augmentation (paper §3.4), normalisation statistics over
// the training split only, write into PREP.tmp-<pid>, rename.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace mg::data {

struct PrepareOptions {
  std::string data;             // dataset root
  std::string layout = "fwh";   // "fwh" or "coma"
  std::string out;              // PREP
  int test_identities = -1;     // K; −1: docs/data.md's default max(2, ⌊N/10⌋)
  int augment = 0;              // number of augmented identities (paper: 10000)
  int augment_m = 5;            // identities per augmented sample (docs/data.md: m = 5)
  bool augment_signed = false;  // random sign per coefficient (docs/data.md, "Signed augmentation")
  int vertices = 0;             // 0: full resolution; else decimate the first mesh, apply to all
  int threads = 0;              // OpenMP threads (0: default); the output does not depend on it
  uint64_t seed = 1;            // augmentation draws
  bool quiet = false;
  std::map<std::string, std::string> coma_neutral;  // coma: subject -> "sequence/frame"
  int coma_frame_step = 1;                          // coma: keep every n-th frame
  // coma: sequences held out as the test split instead of identities (Table 2's folds, docs/data.md
  // "Expression split"); every identity then trains.
  std::vector<std::string> test_expressions;
  std::vector<std::string> command_line;            // recorded in the manifest
};

struct PrepareResult {
  int identities = 0, train_identities = 0, test_identities = 0;
  int meshes = 0, vertices = 0, augmented = 0;
  double seconds = 0;
};

// The split of docs/data.md: the last K of N identities are test. Returns the test identity indices.
// Throws mg::UsageError unless 1 ≤ K ≤ N − 2 (statistics and the reference need ≥ 2 training identities).
std::vector<int> test_split(int n_identities, int k = -1);

PrepareResult prepare(const PrepareOptions& options);

}  // namespace mg::data
