#pragma once
// Reading a JSON file: every reader of a JSON file goes through here, so every refusal reads the
// same way. The message names the file, the position nlohmann reports (line and column), what the
// caller expected the file to be, and quotes the file's bytes as text only (mg::printable).
//   auto j = mg::read_json_file(run + "/run.json", "the run's record (written by meshgrad train)");
//   auto c = mg::read_json_file(path, "a model configuration", mg::Blame::Usage);
#include <string>

#include <nlohmann/json.hpp>

#include "autograd/base/read_file.hpp"

namespace mg {

inline nlohmann::json read_json_file(const std::string& path, const std::string& what, Blame blame = Blame::Data) {
  const std::string text = read_file(path, blame, what);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    fail(blame, msg(path, ": not valid JSON (", printable(e.what(), 400), "); expected ", what));
  }
}

}  // namespace mg
