// The report's figures (paper Figs 3-5, error heat maps, loss curves) as PNG files.
#include <algorithm>
#include <filesystem>
#include <fstream>

#include "autograd/base/error.hpp"
#include "mesh/render/png.hpp"
#include "mesh/render/render_grid.hpp"
#include "mesh/render/render_mesh.hpp"
#include "models/eval/evaluate.hpp"
#include "models/eval/evaluate_figure_meshes.hpp"
#include "mesh/render/plot.hpp"
#include "models/train/run_log.hpp"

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

mesh::Image heat(const mesh::Vertices& V, const mesh::Faces& F, const Eigen::VectorXd& err, double hi) {
  mesh::RenderOptions o = tile_options();
  o.width = kTile + 70;  // room for the colour bar
  o.range_lo = 0;
  o.range_hi = std::max(hi, 1e-9);
  o.units = "mm";
  return mesh::render_mesh(V, F, err, o);
}

void save(nlohmann::json& files, const std::string& out_dir, const std::string& name, const mesh::Image& img) {
  mesh::write_png(out_dir + "/" + name + ".png", img);
  files[name] = name + ".png";
}

void loss_curves(nlohmann::json& files, const std::string& run, size_t index, const std::string& label,
                 const std::string& out_dir) {
  std::vector<mesh::Image> tiles;
  std::vector<std::string> captions;
  for (const model::StageCurves& stage : model::training_curves(run)) {
    if (stage.train_L_total.empty()) continue;
    const plot::Series tr{"train L_total", stage.train_L_total, {31, 119, 180}},
        va{"val objective", stage.val_objective, {255, 127, 14}};
    plot::PlotOptions po;
    po.title = "stage " + stage.stage;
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

nlohmann::json write_figures(const FigureMeshes& figures, const std::vector<MethodOutputs>& methods,
                             const std::vector<std::string>& runs, const std::string& out_dir) {
  nlohmann::json files = nlohmann::json::object();
  for (const FigureSection& s : figures.sections) {
    std::vector<mesh::Image> tiles;
    std::vector<std::string> cap;
    for (const FigureTile& t : s.tiles) {
      tiles.push_back(t.error.size() ? heat(t.V, figures.faces, t.error, s.error_hi) : shaded(t.V, figures.faces));
      cap.push_back(t.caption);
    }
    mesh::GridOptions g;
    g.cols = s.cols;
    g.text_scale = 1;
    g.title = s.title;
    save(files, out_dir, s.key, mesh::compose_grid(tiles, cap, g));
  }
  for (size_t i = 0; i < runs.size(); ++i) loss_curves(files, runs[i], i, methods[i].label, out_dir);
  return {{"files", files}, {"transfer", figures.transfer}};
}

}  // namespace mg::eval
