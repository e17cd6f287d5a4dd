#pragma once
// Checks shared by the eval tests: report.md's tables against metrics.json.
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

// Rows of the first Markdown table after the line starting with `heading` (header and separator
// skipped).
inline std::vector<std::vector<std::string>> table_rows(const std::string& report, const std::string& heading) {
  std::stringstream ss(report);
  std::string line;
  bool in = false;
  int seen = 0;
  std::vector<std::vector<std::string>> rows;
  while (std::getline(ss, line)) {
    if (!in && line.rfind(heading, 0) == 0) in = true;
    else if (in && line.rfind("|", 0) == 0 && ++seen > 2) rows.push_back(split_row(line));
    else if (in && seen > 0 && line.empty()) break;
  }
  return rows;
}

// A report cell against a metrics.json number: 4 significant digits.
inline void check_cell(const std::string& cell, const nlohmann::json& v, const std::string& what) {
  if (v.is_null()) {
    CHECK_MESSAGE((cell == "-" || cell == "n/a"), what, ": ", cell);
    return;
  }
  const double x = v.get<double>(), shown = std::stod(cell);
  CHECK_MESSAGE(std::fabs(shown - x) <= 5e-4 * std::fabs(x) + 1e-300, what, ": ", cell, " vs ", x);
}

inline const nlohmann::json* method_by_label(const nlohmann::json& metrics, const std::string& label) {
  for (auto& x : metrics["methods"])
    if (x["label"] == label) return &x;
  return nullptr;
}

inline const char* table1_heading(const std::string& protocol) {
  return protocol == "authors" ? "## Table 1 (authors' protocol" : "## Table 1 (centroid protocol";
}

// Every numeric cell of a Table 1 (mean, median, "[lo, hi]" per metric) is the metrics.json value
// of its method, protocol and column; returns the labels of the rows found.
inline std::vector<std::string> check_table1(const std::string& report, const nlohmann::json& metrics,
                                             const std::string& protocol) {
  const char* keys[] = {"E_avd", "E_sed", "E_id", "E_exp"};
  std::vector<std::string> labels;
  int numbers = 0;
  for (auto& row : table_rows(report, table1_heading(protocol))) {
    REQUIRE(row.size() == 13);
    labels.push_back(row[0]);
    if (row[0] == "FLAME") continue;
    const nlohmann::json* m = method_by_label(metrics, row[0]);
    REQUIRE_MESSAGE(m != nullptr, "row ", row[0], " has no method in metrics.json");
    for (int c = 0; c < 12; ++c) {
      const nlohmann::json& metric = (*m)[protocol][keys[c / 3]];
      const std::string& cell = row[size_t(1 + c)];
      const std::string what = row[0] + " " + protocol + " " + keys[c / 3];
      if (metric.is_null()) {
        CHECK(cell == "-");
        continue;
      }
      if (c % 3 < 2) {
        check_cell(cell, metric[c % 3 == 0 ? "mean" : "median"], what);
      } else {
        REQUIRE_MESSAGE(cell.size() > 4, what, ": ", cell);
        const auto comma = cell.find(',');
        check_cell(cell.substr(1, comma - 1), metric["ci95"][0], what + " lo");
        check_cell(cell.substr(comma + 1, cell.size() - comma - 2), metric["ci95"][1], what + " hi");
      }
      ++numbers;
    }
  }
  CHECK(numbers > 0);
  return labels;
}

// Both Table 1s, the per-identity table and the linearity table against metrics.json; returns the
// labels of the authors' Table 1.
inline std::vector<std::string> check_table_against_metrics(const std::string& report, const nlohmann::json& metrics) {
  const auto labels = check_table1(report, metrics, "authors");
  CHECK(check_table1(report, metrics, "centroid") == labels);
  for (auto& row : table_rows(report, "### Per test identity")) {
    const nlohmann::json* m = method_by_label(metrics, row[0]);
    REQUIRE_MESSAGE(m != nullptr, row[0]);
    const nlohmann::json& v =
        row[1] == "E_avd" ? (*m)["authors"]["E_avd"]["per_identity"] : (*m)["authors"]["E_id"]["values"];
    REQUIRE(row.size() == v.size() + 2);
    for (size_t i = 0; i < v.size(); ++i) check_cell(row[2 + i], v[i], row[0] + " per identity " + row[1]);
  }
  if (metrics.contains("linearity") && !metrics["linearity"].is_null()) {
    const auto rows = table_rows(report, "## Linearity diagnostic");
    REQUIRE(rows.size() == metrics["linearity"]["fits"].size());
    for (size_t i = 0; i < rows.size(); ++i) {
      const auto& f = metrics["linearity"]["fits"][i];
      CHECK(rows[i][0] == f["fit"].get<std::string>());
      check_cell(rows[i][2], f["train"], rows[i][0] + " train");
      check_cell(rows[i][3], f["test"], rows[i][0] + " test");
    }
  }
  return labels;
}

}  // namespace mg::test
