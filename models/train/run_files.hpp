#pragma once
// The run folder's file names, defined once: train writes them, the run lock cleans up their
// temporaries, infer and eval read them, the CLI prints them. Layout (docs/model.md "Run folder"):
//   RUN/config.json                  the resolved configuration (model_config.hpp to_json)
//   RUN/run.json                     the prepared data the run was trained on, the thread count
//   RUN/reference.obj                the reference mesh (mean training neutral) and the faces
//   RUN/norm_min.npy, norm_max.npy   the per-feature min/max of the model's features (f8, V·d)
//   RUN/hierarchy.safetensors        the coma variant's mesh hierarchy (run_hierarchy.hpp)
//   RUN/.lock                        held by the one train writing the folder (run_lock.hpp)
//   RUN/<stage>/last.safetensors     after every epoch (atomic), with the Adam state: --resume
//   RUN/<stage>/best.safetensors     the lowest validation loss so far (no optimiser state)
//   RUN/<stage>/log.jsonl            one line per epoch (run_log.hpp)
//   RUN/final.safetensors            the last stage's best: what transfer/encode/decode load
#include <string>

namespace mg::model::run_files {

inline constexpr const char* kConfig = "config.json";
inline constexpr const char* kRecord = "run.json";
inline constexpr const char* kReference = "reference.obj";
inline constexpr const char* kNormMin = "norm_min.npy";
inline constexpr const char* kNormMax = "norm_max.npy";
inline constexpr const char* kHierarchy = "hierarchy.safetensors";
inline constexpr const char* kLock = ".lock";
inline constexpr const char* kLast = "last.safetensors";
inline constexpr const char* kBest = "best.safetensors";
inline constexpr const char* kLog = "log.jsonl";
inline constexpr const char* kFinal = "final.safetensors";

// Every file train writes (through an atomic temporary that a killed train may leave behind).
inline constexpr const char* kWritten[] = {kLast,   kBest,      kFinal,   kLog,    kConfig,
                                           kRecord, kReference, kNormMin, kNormMax, kHierarchy};

inline std::string in_run(const std::string& run, const char* file) { return run + "/" + file; }
inline std::string in_stage(const std::string& run, const std::string& stage, const char* file) {
  return run + "/" + stage + "/" + file;
}

}  // namespace mg::model::run_files
