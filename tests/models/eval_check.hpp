#pragma once
// Checks shared by the eval tests: report.md's Table 1 against metrics.json, PNG validity.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

namespace mg::test {

inline std::string slurp(const std::string& path) {
  std::ifstream in(path);
  REQUIRE_MESSAGE(in.good(), path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline std::vector<std::string> split_row(const std::string& line) {
  std::vector<std::string> cells;
  std::stringstream ss(line.substr(1));
  std::string c;
  while (std::getline(ss, c, '|')) {
    const auto a = c.find_first_not_of(' '), b = c.find_last_not_of(' ');
    cells.push_back(a == std::string::npos ? "" : c.substr(a, b - a + 1));
  }
  return cells;
}

// Rows of the "## Table 1" Markdown table (header and separator skipped): label + 8 cells.
inline std::vector<std::vector<std::string>> table1_rows(const std::string& report) {
  std::stringstream ss(report);
  std::string line;
  bool in = false;
  int seen = 0;
  std::vector<std::vector<std::string>> rows;
  while (std::getline(ss, line)) {
    if (line == "## Table 1") in = true;
    else if (in && line.rfind("|", 0) == 0 && ++seen > 2) rows.push_back(split_row(line));
    else if (in && seen > 0 && line.empty()) break;
  }
  return rows;
}

// Every numeric cell of Table 1 is the metrics.json value of its method and column; returns the
// labels of the rows found.
inline std::vector<std::string> check_table_against_metrics(const std::string& report, const nlohmann::json& metrics) {
  const char* keys[] = {"E_avd", "E_sed", "E_id", "E_exp"};
  std::vector<std::string> labels;
  int numbers = 0;
  for (auto& row : table1_rows(report)) {
    REQUIRE(row.size() == 9);
    labels.push_back(row[0]);
    if (row[0] == "FLAME") continue;
    const nlohmann::json* m = nullptr;
    for (auto& x : metrics["methods"])
      if (x["label"] == row[0]) m = &x;
    REQUIRE_MESSAGE(m != nullptr, "row ", row[0], " has no method in metrics.json");
    for (int c = 0; c < 8; ++c) {
      const nlohmann::json& metric = (*m)[keys[c / 2]];
      const std::string& cell = row[size_t(1 + c)];
      if (metric.is_null()) {
        CHECK(cell == "-");
        continue;
      }
      const double v = metric[c % 2 == 0 ? "mean" : "median"].get<double>();
      const double shown = std::stod(cell);
      CHECK_MESSAGE(std::fabs(shown - v) <= 5e-4 * std::fabs(v) + 1e-300, row[0], " ", keys[c / 2], ": ", cell, " vs ", v);
      ++numbers;
    }
  }
  CHECK(numbers > 0);
  return labels;
}

}  // namespace mg::test
