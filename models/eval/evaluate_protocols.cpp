// Table 1's numbers under the two alignment protocols (docs/evaluation.md; paper §4.2, the
// authors' src/measurement.py): per-mesh E_avd / E_sed, per-group E_id / E_exp, mean, median and
// a bootstrap interval over test identities.
#include <map>

#include "autograd/base/error.hpp"
#include "mesh/metrics.hpp"
#include "mesh/rigid_align.hpp"
#include "mesh/spatial_edge_difference.hpp"
#include "models/eval/evaluate.hpp"

namespace mg::eval {

namespace {

using json = nlohmann::json;

// Where each test mesh sits: the slot of its identity in prep.test_identities() and the groups.
struct TestIndex {
  std::vector<int> slot;                        // per test mesh
  std::vector<std::vector<int>> by_id, by_exp;  // test mesh indices per identity / expression
  std::vector<std::string> id_names, exp_names;
  std::vector<std::vector<std::pair<int, int>>> exp_slots;  // per expression: (slot, test mesh)
};

TestIndex index_test(const data::PreparedData& prep) {
  const auto& tm = prep.test_meshes();
  std::map<int, int> slot_of;
  for (int id : prep.test_identities()) slot_of.emplace(id, int(slot_of.size()));
  std::map<int, std::vector<int>> by_id, by_exp;
  TestIndex x;
  for (size_t t = 0; t < tm.size(); ++t) {
    x.slot.push_back(slot_of.at(prep.mesh_identity(tm[t])));
    by_id[prep.mesh_identity(tm[t])].push_back(int(t));
    by_exp[prep.mesh_expression(tm[t])].push_back(int(t));
  }
  for (auto& [id, v] : by_id) x.by_id.push_back(v), x.id_names.push_back(prep.identity_names()[size_t(id)]);
  for (auto& [e, v] : by_exp) {
    x.by_exp.push_back(v);
    x.exp_names.push_back(prep.expression_names()[size_t(e)]);
    x.exp_slots.emplace_back();
    for (int t : v) x.exp_slots.back().emplace_back(x.slot[size_t(t)], t);
  }
  return x;
}

json stat(const std::vector<double>& v, const Interval& ci) {
  return {{"mean", mesh::mean_of(v)}, {"median", mesh::median_of(v)}, {"ci95", {ci[0], ci[1]}}, {"values", v}};
}

// Mean of per-mesh values over each identity slot's meshes.
std::vector<double> per_identity(const std::vector<double>& v, const std::vector<int>& slot, size_t n) {
  std::vector<double> sum(n, 0.0), count(n, 0.0), out(n);
  for (size_t k = 0; k < v.size(); ++k) sum[size_t(slot[k])] += v[k], count[size_t(slot[k])] += 1.0;
  for (size_t s = 0; s < n; ++s) out[s] = sum[s] / count[s];
  return out;
}

// Authors' protocol for E_id / E_exp: each group's meshes rigidly aligned (rotation + translation,
// all vertices) to the group's first mesh; the first stays as it is.
std::vector<mesh::Vertices> align_groups(const std::vector<mesh::Vertices>& parts,
                                         const std::vector<std::vector<int>>& groups) {
  std::vector<mesh::Vertices> out = parts;
  for (const auto& g : groups)
    for (size_t k = 1; k < g.size(); ++k) out[size_t(g[k])] = mesh::align_to(parts[size_t(g[k])], parts[size_t(g[0])]);
  return out;
}

json spread(const std::vector<mesh::Vertices>& parts, const std::vector<std::vector<int>>& groups,
            const std::vector<std::string>& names, const std::vector<std::vector<int>>& draws, double level,
            const std::vector<std::vector<std::pair<int, int>>>* exp_slots) {
  std::vector<std::vector<mesh::Vertices>> g;
  for (auto& idx : groups) {
    g.emplace_back();
    for (int i : idx) g.back().push_back(parts[size_t(i)]);
  }
  const std::vector<double> v = mesh::decomposition_error(g).per_group;
  Interval ci;
  if (exp_slots) ci = expression_spread_interval(parts, *exp_slots, draws, level);  // E_exp
  else {                                                                            // E_id: one value per identity slot
    std::vector<int> own(v.size());
    for (size_t s = 0; s < own.size(); ++s) own[s] = int(s);
    ci = grouped_mean_interval(v, own, draws, level);
  }
  json j = stat(v, ci);
  j["groups"] = names;
  return j;
}

}  // namespace

const char* protocol_key(Protocol p) { return p == Protocol::Authors ? "authors" : "centroid"; }

json protocol_metrics(const MethodOutputs& m, const data::PreparedData& prep, Protocol p,
                      const std::vector<std::vector<int>>& draws, double level) {
  const auto& tm = prep.test_meshes();
  if (m.full.size() != tm.size())
    throw Error(msg("eval: ", m.label, ": ", m.full.size(), " reconstructions for ", tm.size(), " test meshes"));
  const TestIndex x = index_test(prep);
  const bool authors = p == Protocol::Authors;
  const std::vector<int>& front = prep.front_face();  // empty: every vertex
  // A reconstruction placed on its target (authors: Kabsch over the front face; centroid: as it
  // is, both already centred) and its E_avd (authors: over the front face; centroid: every vertex).
  auto placed = [&](const mesh::Vertices& rec, const mesh::Vertices& target) {
    return authors ? mesh::align_to(rec, target, front) : rec;
  };
  auto distance = [&](const mesh::Vertices& target, const mesh::Vertices& rec) {
    return authors ? mesh::average_vertex_distance(target, rec, front) : mesh::average_vertex_distance(target, rec);
  };
  std::vector<double> avd, sed;
  for (size_t t = 0; t < tm.size(); ++t) {
    const mesh::Vertices orig = centred(prep.mesh(tm[t]));
    // Authors: Kabsch fit over the front face, E_avd over the front face; E_sed (rigid-invariant)
    // on the aligned mesh over every edge. Centroid: both meshes centred, every vertex.
    const mesh::Vertices rec = placed(m.full[t], orig);
    avd.push_back(distance(orig, rec));
    sed.push_back(mesh::spatial_edge_difference(orig, rec, prep.faces()).mean);
  }
  const size_t n = prep.test_identities().size();
  json j = {{"E_avd", stat(avd, grouped_mean_interval(avd, x.slot, draws, level))},
            {"E_sed", stat(sed, grouped_mean_interval(sed, x.slot, draws, level))}};
  j["E_avd"]["per_identity"] = per_identity(avd, x.slot, n);
  j["E_sed"]["per_identity"] = per_identity(sed, x.slot, n);
  if (!m.decomposes) {
    j["E_id"] = j["E_exp"] = nullptr;
    return j;
  }
  // Accuracy of the parts: each identity mesh against the test identity's true neutral M_id, each
  // expression mesh against the true expression on the mean face M_exp, aligned as E_avd is.
  // Not in the paper's Table 1; it says which part a reconstruction error comes from.
  std::vector<double> avd_id, avd_exp;
  for (size_t t = 0; t < tm.size(); ++t) {
    const mesh::Vertices id_true = centred(prep.identity_mesh_vertices(tm[t]));
    const mesh::Vertices exp_true = centred(prep.exp_mesh(prep.exp_target(tm[t])));
    avd_id.push_back(distance(id_true, placed(m.identity[t], id_true)));
    avd_exp.push_back(distance(exp_true, placed(m.expression[t], exp_true)));
  }
  j["E_avd_identity"] = stat(avd_id, grouped_mean_interval(avd_id, x.slot, draws, level));
  j["E_avd_expression"] = stat(avd_exp, grouped_mean_interval(avd_exp, x.slot, draws, level));
  const auto id_parts = authors ? align_groups(m.identity, x.by_id) : m.identity;
  const auto exp_parts = authors ? align_groups(m.expression, x.by_exp) : m.expression;
  j["E_id"] = spread(id_parts, x.by_id, x.id_names, draws, level, nullptr);
  j["E_exp"] = spread(exp_parts, x.by_exp, x.exp_names, draws, level, &x.exp_slots);
  return j;
}

json method_metrics(const MethodOutputs& m, const data::PreparedData& prep, const Bootstrap& b) {
  const auto draws = bootstrap_draws(int(prep.test_identities().size()), b);
  json j = {{"label", m.label}, {"kind", m.kind}, {"source", m.source}, {"config", m.config}};
  for (Protocol p : {Protocol::Authors, Protocol::Centroid})
    j[protocol_key(p)] = protocol_metrics(m, prep, p, draws, b.level);
  return j;
}

json protocol_description(const data::PreparedData& prep, const Bootstrap& b) {
  const auto& ff = prep.front_face();
  json front = ff.empty() ? json(nullptr)
                          : json{{"vertices", ff.size()}, {"of", prep.vertices()}, {"source", "PREP/front_face.npy"}};
  const std::string where = ff.empty()
                                ? "every vertex (PREP has no front_face.npy)"
                                : "the " + std::to_string(ff.size()) + " front-face vertices (PREP/front_face.npy)";
  return {
      {"authors",
       {{"name", "authors' protocol (src/measurement.py; paper §4.2)"},
        {"front_face", front},
        {"E_avd",
         "each reconstruction rigidly aligned to its target (Kabsch: rotation + translation, no scale), fitted "
         "over " +
             where + "; E_avd over " + where},
        {"E_sed", "on the aligned reconstruction, every edge (E_sed is invariant to rigid motion)"},
        {"E_id_E_exp", "each identity (expression) group's meshes rigidly aligned to the group's first mesh over every "
                       "vertex, then the spread over every vertex"}}},
      {"centroid",
       {{"name", "centroid protocol"},
        {"E_avd", "every mesh minus its own vertex centroid, every vertex; no rotation or scale fitted"},
        {"E_sed", "on the centred meshes, every edge"},
        {"E_id_E_exp", "every mesh minus its own centroid, spread over every vertex"}}},
      {"bootstrap",
       {{"resamples", b.resamples},
        {"seed", b.seed},
        {"level", b.level},
        {"unit", "test identities, with replacement"},
        {"interval", "percentile (linear interpolation between order statistics)"},
        {"statistics",
         "E_avd/E_sed: mean over the drawn identities' meshes; E_id: mean of the drawn identities' values; "
         "E_exp: per-expression spreads recomputed over the drawn identities' meshes, then their mean"},
        {"paired", "the same draws for every metric, method and protocol"}}}};
}

}  // namespace mg::eval
