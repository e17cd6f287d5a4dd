#pragma once
// Sections of report.md (internal to evaluate_report*.cpp). Each reads only the parsed
// metrics.json it is given, so every number printed is a number in the file.
#include <ostream>
#include <string>

#include <nlohmann/json.hpp>

namespace mg::eval::report {

std::string num(const nlohmann::json& v);  // 4 significant digits, "-" for a non-number
const nlohmann::json* find_kind(const nlohmann::json& methods, const std::string& kind);

// "## Table 1 (authors' protocol ...)" or "## Table 1 (centroid protocol ...)": per method, mean,
// median and 95 % interval of E_avd, E_sed, E_id, E_exp under metrics.methods[].<protocol>.
void table1(std::ostream& r, const nlohmann::json& metrics, const std::string& protocol);
// Per test identity, E_avd (mean over its meshes) and E_id, authors' protocol.
void per_identity_table(std::ostream& r, const nlohmann::json& metrics);
// Per method, E_avd of the identity meshes against M_id and of the expression meshes against
// M_exp (authors' protocol).
void parts_table(std::ostream& r, const nlohmann::json& metrics);
// The baselines' identities and the ranks used (requested, clamped).
void baseline_section(std::ostream& r, const nlohmann::json& metrics);
// metrics.linearity as a table.
void linearity_section(std::ostream& r, const nlohmann::json& metrics);
// Ours (methods[0]) against the bilinear model on E_id, E_exp, E_avd, authors' protocol, with
// whether the 95 % intervals overlap.
void verdict(std::ostream& r, const nlohmann::json& metrics);

}  // namespace mg::eval::report
