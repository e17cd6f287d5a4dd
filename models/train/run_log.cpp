#include "models/train/run_log.hpp"

#include <filesystem>
#include <limits>

#include "autograd/base/error.hpp"
#include "autograd/base/read_file.hpp"
#include "models/net/model_config.hpp"
#include "models/train/run_files.hpp"

namespace mg::model {

namespace {

// "train" and "val" hold a number (or null, a non-finite one) per loss term.
bool terms_object(const nlohmann::json& j, const char* key) {
  if (!j.contains(key)) return true;
  const nlohmann::json& t = j.at(key);
  if (!t.is_object()) return false;
  for (auto& v : t)
    if (!v.is_number() && !v.is_null()) return false;
  return true;
}

bool is_record(const nlohmann::json& j) {
  return j.is_object() && j.contains("epoch") && j["epoch"].is_number_integer() && j["epoch"].get<int64_t>() >= 0 &&
         j["epoch"].get<int64_t>() <= std::numeric_limits<int>::max() && terms_object(j, "train") &&
         terms_object(j, "val");
}

double term(const nlohmann::json& record, const char* group, const char* key) {
  if (!record.contains(group) || !record[group].contains(key) || record[group][key].is_null()) return 0.0;
  return record[group][key].get<double>();
}

}  // namespace

std::vector<LogRecord> read_log(const std::string& path) {
  std::vector<LogRecord> records;
  if (!std::filesystem::exists(path)) return records;
  const std::string text = read_file(path);
  int number = 0;
  for (size_t at = 0; at < text.size();) {
    const size_t end = std::min(text.find('\n', at), text.size());
    const std::string line = text.substr(at, end - at);
    at = end + 1;
    ++number;
    if (line.empty()) continue;
    nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_discarded() || !is_record(j))
      throw Error(msg(path, ": line ", number,
                      " is not a log record (expected a JSON object with an integer \"epoch\" ",
                      ">= 0 and \"train\", \"val\" objects of numbers): ", printable(line)));
    records.push_back({j["epoch"].get<int>(), std::move(j), line});
  }
  return records;
}

std::vector<StageCurves> training_curves(const std::string& run) {
  const Config c = load_config(run_files::in_run(run, run_files::kConfig));
  std::vector<StageCurves> out;
  for (const std::string& stage : stage_names(c.model)) {
    const std::string path = run_files::in_stage(run, stage, run_files::kLog);
    if (!std::filesystem::exists(path)) continue;
    StageCurves s{stage, {}, {}};
    for (const LogRecord& r : read_log(path)) {
      s.train_L_total.push_back(term(r.json, "train", "L_total"));
      s.val_objective.push_back(term(r.json, "val", "objective"));
    }
    out.push_back(std::move(s));
  }
  return out;
}

}  // namespace mg::model
