// Which meshes the report's figures show, with their per-vertex errors: shared by the PNG figures
// (evaluate_figures.cpp) and report.html (evaluate_html.cpp).
#include "models/eval/evaluate_figure_meshes.hpp"

#include <algorithm>
#include <cstdio>

#include "models/infer/latent_ops.hpp"
#include "models/infer/trained_model.hpp"

namespace mg::eval {

namespace {

Eigen::VectorXd vertex_error(const mesh::Vertices& truth, const mesh::Vertices& V) {
  return (truth - V).rowwise().norm();
}

// Up to n test meshes spread over the test set, non-neutral expressions first (they show more).
std::vector<int> pick(const data::PreparedData& prep, int n) {
  std::vector<int> nonneutral, all;
  const auto& tm = prep.test_meshes();
  for (size_t t = 0; t < tm.size(); ++t) {
    all.push_back(int(t));
    if (prep.mesh_expression(tm[t]) != 0) nonneutral.push_back(int(t));
  }
  const auto& from = nonneutral.size() >= size_t(n) ? nonneutral : all;
  std::vector<int> out;
  for (int i = 0; i < n && i < int(from.size()); ++i)
    out.push_back(from[size_t(double(i) * double(from.size()) / double(std::min<size_t>(size_t(n), from.size())))]);
  return out;
}

std::string caption(const data::PreparedData& prep, int k) {
  return prep.identity_names()[size_t(prep.mesh_identity(k))] + "/" +
         prep.expression_names()[size_t(prep.mesh_expression(k))];
}

// Rows input / identity / expression / output of methods[0] on the shown test meshes.
FigureSection decomposition(const MethodOutputs& ours, const data::PreparedData& prep, const std::vector<int>& shown) {
  const auto& tm = prep.test_meshes();
  FigureSection s{"decomposition",
                  "Decomposition (" + ours.label + "): input / identity mesh / expression mesh / output",
                  int(shown.size()),
                  0,
                  {}};
  const char* rows[] = {"input ", "identity ", "expression ", "output "};
  for (int row = 0; row < 4; ++row)
    for (int t : shown) {
      const size_t i = size_t(t);
      const mesh::Vertices V = row == 0   ? centred(prep.mesh(tm[i]))
                               : row == 1 ? ours.identity[i]
                               : row == 2 ? ours.expression[i]
                                          : ours.full[i];
      s.tiles.push_back({V, {}, rows[row] + caption(prep, tm[i])});
    }
  return s;
}

// Per-vertex reconstruction error, one row per method, one shared colour range.
FigureSection reconstruction_error(const std::vector<MethodOutputs>& methods, const data::PreparedData& prep,
                                   const std::vector<int>& shown) {
  const auto& tm = prep.test_meshes();
  FigureSection s{
      "reconstruction_error", "Reconstruction error per vertex (mm), rows: methods", int(shown.size()), 0, {}};
  for (auto& m : methods)
    for (int t : shown) {
      const size_t i = size_t(t);
      Eigen::VectorXd e = vertex_error(centred(prep.mesh(tm[i])), m.full[i]);
      s.error_hi = std::max(s.error_hi, e.maxCoeff());
      const std::string cap = m.label + " " + caption(prep, tm[i]) + " mean " + short_number(e.mean()) + " mm";
      s.tiles.push_back({m.full[i], std::move(e), cap});
    }
  return s;
}

// Fig. 4: A = identity a with a non-neutral expression, B = identity b with the last one.
FigureSection interpolation(const model::TrainedModel& net, const data::PreparedData& prep, int a, int b) {
  const int E = prep.expressions(), ea = std::min(1, E - 1), eb = E - 1;
  const auto cells = model::interpolate(net, prep.mesh(a * E + ea), prep.mesh(b * E + eb), 0.25);
  FigureSection s{"interpolation",
                  "Latent interpolation " + caption(prep, a * E + ea) + " -> " + caption(prep, b * E + eb) +
                      " (rows: z_id, columns: z_exp)",
                  0,
                  0,
                  {}};
  for (auto& c : cells) {
    s.cols = std::max(s.cols, c.j + 1);
    s.tiles.push_back({centred(c.V), {}, "id " + short_number(c.t_id) + " exp " + short_number(c.t_exp)});
  }
  return s;
}

// Fig. 5: up to 3 expressions of identity a onto identity b's neutral; ground truth = mesh (b, j).
FigureSection transfer(const std::vector<MethodOutputs>& methods, const data::PreparedData& prep, int a, int b,
                       nlohmann::json& numbers) {
  const int E = prep.expressions();
  std::vector<const MethodOutputs*> ms{&methods.at(0)};
  for (auto& m : methods)
    if (m.kind == "bilinear" && m.transfer) ms.push_back(&m);
  const mesh::Vertices target = prep.mesh(b * E);
  FigureSection s{"transfer",
                  "Expression transfer onto " + caption(prep, b * E) + ": error to ground truth per vertex (mm)",
                  int(3 + ms.size()),
                  0,
                  {}};
  for (int j = 1; j < E && j <= 3; ++j) {
    const mesh::Vertices src = prep.mesh(a * E + j), gt = centred(prep.mesh(b * E + j));
    s.tiles.push_back({centred(src), {}, "source " + caption(prep, a * E + j)});
    s.tiles.push_back({centred(target), {}, "target " + caption(prep, b * E)});
    s.tiles.push_back({gt, {}, "ground truth"});
    for (auto* m : ms) {
      mesh::Vertices V = m->transfer(src, target);
      Eigen::VectorXd e = vertex_error(gt, V);
      s.error_hi = std::max(s.error_hi, e.maxCoeff());
      numbers.push_back({{"method", m->label},
                         {"source", caption(prep, a * E + j)},
                         {"target", caption(prep, b * E)},
                         {"E_avd", e.mean()}});
      const std::string cap = m->label + " mean " + short_number(e.mean()) + " mm";
      s.tiles.push_back({std::move(V), std::move(e), cap});
    }
  }
  return s;
}

}  // namespace

std::string short_number(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", v);
  return b;
}

FigureMeshes figure_meshes(const std::vector<MethodOutputs>& methods, const data::PreparedData& prep,
                           const std::vector<std::string>& runs, int n_meshes) {
  FigureMeshes out;
  out.faces = prep.faces();
  const std::vector<int> shown = pick(prep, n_meshes);
  const MethodOutputs& ours = methods.at(0);
  if (ours.decomposes) out.sections.push_back(decomposition(ours, prep, shown));
  out.sections.push_back(reconstruction_error(methods, prep, shown));
  const auto& test_ids = prep.test_identities();
  if (ours.decomposes && test_ids.size() >= 2 && prep.grid()) {
    const model::TrainedModel net = model::TrainedModel::open(runs.at(0));
    out.sections.push_back(interpolation(net, prep, test_ids[0], test_ids[1]));
    out.sections.push_back(transfer(methods, prep, test_ids[0], test_ids[1], out.transfer));
  }
  return out;
}

}  // namespace mg::eval
