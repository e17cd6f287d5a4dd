#pragma once
// RUN/<stage>/log.jsonl, the one reader: train's --resume keeps the records of the epochs its
// checkpoint holds, eval's metrics.json and the report's loss curves plot them. One JSON object per
// line and epoch, written by train.cpp: {"epoch", "stage", "lr", "train": {term: value},
// "val": {term: value, "objective"}, "seconds", "step_seconds", "steps", "skipped", "best"}.
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace mg::model {

struct LogRecord {
  int epoch = 0;
  nlohmann::json json;  // the whole record
  std::string text;     // the line as it was read
};

// Every record of a log, in file order; a missing file has none, empty lines are skipped. A line
// that is not a record (not JSON, not an object, no integer "epoch" >= 0, "train" or "val" not an
// object of numbers) is an mg::Error naming the file and the line number and quoting the line as
// text.
std::vector<LogRecord> read_log(const std::string& path);

// The loss curves of one stage: per epoch, the training L_total and the validation objective (0
// where the record holds none: an epoch whose every step was skipped, or a non-finite value, which
// JSON writes as null).
struct StageCurves {
  std::string stage;
  std::vector<double> train_L_total, val_objective;
};

// The curves of every stage of the run's model (RUN/config.json) that has a log, in training order.
std::vector<StageCurves> training_curves(const std::string& run);

}  // namespace mg::model
