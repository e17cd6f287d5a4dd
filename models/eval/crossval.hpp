#pragma once
// `meshgrad crossval`: the folds of an expression split pooled into one table (paper §4.4, Table 2;
// docs/evaluation.md, "Table 2"). Each fold is a `meshgrad eval` output (DIR/metrics.json) on a
// PREP made with `prepare --test-expressions SEQ`: every subject trains on the other sequences
// and is tested on SEQ, so over all folds every mesh is tested once.
//
//   CrossvalOptions o; o.folds = {"F1/eval", "F2/eval", ...}; o.out = "OUT";
//   nlohmann::json t = run_crossval(o);   // writes OUT/table2.json, OUT/table2.md, OUT/table2_folds.png
//
// Per method (matched by label across folds) and per fold: the mean and median over the fold's
// test meshes of each mesh's mean vertex distance (mm) under `protocol`, with the fold's own 95 %
// interval from eval. Pooled: the same over every fold's meshes, intervals by resampling subjects
// with replacement (each subject's meshes of every fold go together; the same draws for every
// method and both statistics).
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "models/eval/evaluate.hpp"

namespace mg::eval {

struct CrossvalOptions {
  std::vector<std::string> folds;     // eval output folders, each with metrics.json
  std::string out;                    // where the table goes
  std::string protocol = "centroid";  // "centroid" or "authors" (docs/evaluation.md)
  Bootstrap bootstrap;
  bool quiet = false;
};

// Throws mg::UsageError for bad options (no folds, an unknown protocol), mg::Error naming the fold
// for a folder without metrics.json, a fold of an identity split, two folds holding out one
// sequence, a fold with no test meshes or methods that differ between folds. Writes nothing then.
nlohmann::json run_crossval(const CrossvalOptions& o);

}  // namespace mg::eval
