// The report's figures (paper Figs 3-5, error heat maps, loss curves) as PNG files.
#include <algorithm>
#include <filesystem>
#include <fstream>

#include "autograd/error.hpp"
#include "mesh/metrics.hpp"
#include "mesh/png.hpp"
#include "mesh/render_grid.hpp"
#include "mesh/render_mesh.hpp"
#include "models/evaluate.hpp"
#include "models/latent_ops.hpp"
#include "models/plot.hpp"

namespace fs = std::filesystem;

namespace mg::eval {

namespace {

constexpr int kTile = 220;

mesh::RenderOptions tile_options() {
  mesh::RenderOptions o;
  o.width = o.height = kTile;
  return o;
}

mesh::Image shaded(const mesh::Vertices& V, const mesh::Faces& F) { return mesh::render_mesh(V, F, tile_options()); }

Eigen::VectorXd vertex_error(const mesh::Vertices& truth, const mesh::Vertices& V) {
  return (truth - V).rowwise().norm();
}

mesh::Image heat(const mesh::Vertices& V, const mesh::Faces& F, const Eigen::VectorXd& err, double hi) {
  mesh::RenderOptions o = tile_options();
  o.width = kTile + 70;  // room for the colour bar
  o.range_lo = 0;
  o.range_hi = std::max(hi, 1e-9);
  o.units = "mm";
  return mesh::render_mesh(V, F, err, o);
}

std::string fmt(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", v);
  return b;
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
  return prep.identity_names()[size_t(prep.mesh_identity(k))] + "/" + prep.expression_names()[size_t(prep.mesh_expression(k))];
}

void save(nlohmann::json& files, const std::string& out_dir, const std::string& name, const mesh::Image& img) {
  mesh::write_png(out_dir + "/" + name + ".png", img);
  files[name] = name + ".png";
}

void loss_curves(nlohmann::json& files, const std::string& run, size_t index, const std::string& label,
                 const std::string& out_dir) {
  std::vector<mesh::Image> tiles;
  std::vector<std::string> captions;
  for (const auto& entry : {"id", "exp", "fusion", "e2e", "ae"}) {
    std::ifstream in(run + "/" + entry + "/log.jsonl");
    if (!in) continue;
    plot::Series tr{"train L_total", {}, {31, 119, 180}}, va{"val objective", {}, {255, 127, 14}};
    std::string line;
    while (std::getline(in, line)) {
      auto j = nlohmann::json::parse(line, nullptr, false);
      if (j.is_discarded()) continue;
      tr.y.push_back(j.value("train", nlohmann::json::object()).value("L_total", 0.0));
      va.y.push_back(j.value("val", nlohmann::json::object()).value("objective", 0.0));
    }
    if (tr.y.empty()) continue;
    plot::PlotOptions po;
    po.title = std::string("stage ") + entry;
    tiles.push_back(plot::line_plot({tr, va}, po));
    captions.push_back("");
  }
  if (tiles.empty()) return;
  mesh::GridOptions g;
  g.cols = 2;
  g.title = "Training curves: " + label + " (log scale)";
  save(files, out_dir, "curves_" + std::to_string(index), mesh::compose_grid(tiles, captions, g));
}

}  // namespace

nlohmann::json write_figures(const std::vector<MethodOutputs>& methods, const data::PreparedData& prep,
                             const std::vector<std::string>& runs, const std::string& out_dir, int n_meshes) {
  nlohmann::json files = nlohmann::json::object();
  const mesh::Faces& F = prep.faces();
  const auto& tm = prep.test_meshes();
  const std::vector<int> shown = pick(prep, n_meshes);
  const MethodOutputs& ours = methods.at(0);

  // Fig. 3: input, identity mesh, expression mesh.
  if (ours.decomposes) {
    std::vector<mesh::Image> tiles;
    std::vector<std::string> cap;
    for (int row = 0; row < 3; ++row)
      for (int t : shown) {
        const mesh::Vertices V = row == 0 ? centred(prep.mesh(tm[size_t(t)])) : row == 1 ? ours.identity[size_t(t)] : ours.expression[size_t(t)];
        tiles.push_back(shaded(V, F));
        cap.push_back((row == 0 ? "input " : row == 1 ? "identity " : "expression ") + caption(prep, tm[size_t(t)]));
      }
    mesh::GridOptions g;
    g.cols = int(shown.size());
    g.text_scale = 1;
    g.title = "Decomposition (" + ours.label + "): input / identity mesh / expression mesh";
    save(files, out_dir, "decomposition", mesh::compose_grid(tiles, cap, g));
  }

  // Per-vertex reconstruction error, one row per method, a shared colour range.
  {
    double hi = 0;
    std::vector<Eigen::VectorXd> errs;
    for (auto& m : methods)
      for (int t : shown) {
        errs.push_back(vertex_error(centred(prep.mesh(tm[size_t(t)])), m.full[size_t(t)]));
        hi = std::max(hi, errs.back().maxCoeff());
      }
    std::vector<mesh::Image> tiles;
    std::vector<std::string> cap;
    size_t e = 0;
    for (auto& m : methods)
      for (int t : shown) {
        tiles.push_back(heat(m.full[size_t(t)], F, errs[e], hi));
        cap.push_back(m.label + " " + caption(prep, tm[size_t(t)]) + " mean " + fmt(errs[e].mean()) + " mm");
        ++e;
      }
    mesh::GridOptions g;
    g.cols = int(shown.size());
    g.text_scale = 1;
    g.title = "Reconstruction error per vertex (mm), rows: methods";
    save(files, out_dir, "reconstruction_error", mesh::compose_grid(tiles, cap, g));
  }

  const auto& test_ids = prep.test_identities();
  nlohmann::json transfer_numbers = nlohmann::json::array();
  if (ours.decomposes && test_ids.size() >= 2 && prep.grid()) {
    const int E = prep.expressions(), a = test_ids[0], b = test_ids[1];
    // Fig. 4: A = identity a with a non-neutral expression, B = identity b with another one.
    const int ea = std::min(1, E - 1), eb = E - 1;
    const model::TrainedModel net = model::TrainedModel::open(runs.at(0));
    const mesh::Vertices A = prep.mesh(a * E + ea), B = prep.mesh(b * E + eb);
    const auto cells = model::interpolate(net, A, B, 0.25);
    std::vector<mesh::Image> tiles;
    std::vector<std::string> cap;
    int cols = 0;
    for (auto& c : cells) {
      cols = std::max(cols, c.j + 1);
      tiles.push_back(shaded(centred(c.V), F));
      cap.push_back("id " + fmt(c.t_id) + " exp " + fmt(c.t_exp));
    }
    mesh::GridOptions g;
    g.cols = cols;
    g.text_scale = 1;
    g.title = "Latent interpolation " + caption(prep, a * E + ea) + " -> " + caption(prep, b * E + eb) +
              " (rows: z_id, columns: z_exp)";
    save(files, out_dir, "interpolation", mesh::compose_grid(tiles, cap, g));

    // Fig. 5: expressions of identity a onto identity b's neutral; ground truth = mesh (b, j).
    std::vector<const MethodOutputs*> tm_methods{&ours};
    for (auto& m : methods)
      if (m.kind == "bilinear" && m.transfer) tm_methods.push_back(&m);
    std::vector<int> exprs;
    for (int j = 1; j < E && exprs.size() < 3; ++j) exprs.push_back(j);
    const mesh::Vertices target = prep.mesh(b * E);
    std::vector<std::vector<mesh::Vertices>> results(exprs.size());
    std::vector<std::vector<Eigen::VectorXd>> errors(exprs.size());
    double hi = 0;
    for (size_t r = 0; r < exprs.size(); ++r) {
      const mesh::Vertices src = prep.mesh(a * E + exprs[r]), gt = centred(prep.mesh(b * E + exprs[r]));
      for (auto* m : tm_methods) {
        results[r].push_back(m->transfer(src, target));
        errors[r].push_back(vertex_error(gt, results[r].back()));
        hi = std::max(hi, errors[r].back().maxCoeff());
        transfer_numbers.push_back({{"method", m->label}, {"source", caption(prep, a * E + exprs[r])},
                                    {"target", caption(prep, b * E)}, {"E_avd", errors[r].back().mean()}});
      }
    }
    tiles.clear();
    cap.clear();
    for (size_t r = 0; r < exprs.size(); ++r) {
      tiles.push_back(shaded(centred(prep.mesh(a * E + exprs[r])), F));
      cap.push_back("source " + caption(prep, a * E + exprs[r]));
      tiles.push_back(shaded(centred(target), F));
      cap.push_back("target " + caption(prep, b * E));
      tiles.push_back(shaded(centred(prep.mesh(b * E + exprs[r])), F));
      cap.push_back("ground truth");
      for (size_t k = 0; k < tm_methods.size(); ++k) {
        tiles.push_back(heat(results[r][k], F, errors[r][k], hi));
        cap.push_back(tm_methods[k]->label + " mean " + fmt(errors[r][k].mean()) + " mm");
      }
    }
    g.cols = int(3 + tm_methods.size());
    g.title = "Expression transfer onto " + caption(prep, b * E) + ": error to ground truth per vertex (mm)";
    save(files, out_dir, "transfer", mesh::compose_grid(tiles, cap, g));
  }

  for (size_t i = 0; i < runs.size(); ++i) loss_curves(files, runs[i], i, methods[i].label, out_dir);
  return {{"files", files}, {"transfer", transfer_numbers}};
}

}  // namespace mg::eval
