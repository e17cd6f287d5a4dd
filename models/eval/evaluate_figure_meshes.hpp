#pragma once
// The meshes the report shows (internal to evaluate_figures.cpp and evaluate_html.cpp). One
// selection feeds both the PNG figures and report.html, so the static and the 3D views show the
// same meshes with the same per-vertex errors and colour ranges.
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "models/eval/evaluate.hpp"

namespace mg::eval {

struct FigureTile {
  mesh::Vertices V;       // #V by 3, mm, centroid removed
  Eigen::VectorXd error;  // per-vertex distance to the truth (mm); empty: a grey shaded mesh
  std::string caption;
};

struct FigureSection {
  std::string key;  // file stem: "decomposition", "reconstruction_error", "interpolation", "transfer"
  std::string title;
  int cols = 1;         // tiles are row-major in a grid of this many columns
  double error_hi = 0;  // the section's shared colour range is 0..error_hi (mm)
  std::vector<FigureTile> tiles;
};

struct FigureMeshes {
  mesh::Faces faces;  // the shared topology of every tile
  std::vector<FigureSection> sections;
  nlohmann::json transfer = nlohmann::json::array();  // metrics.json figures.transfer
};

// Up to n_meshes test meshes (non-neutral first): the decomposition of methods[0] (input,
// identity, expression, output), every method's reconstruction error, and, when the first run
// decomposes and there are two test identities on a grid, the latent interpolation and the
// expression transfer of runs[0] (and the bilinear model's transfer when it has one).
FigureMeshes figure_meshes(const std::vector<MethodOutputs>& methods, const data::PreparedData& prep,
                           const std::vector<std::string>& runs, int n_meshes);

// "%.3g" of v, the precision of the figures' captions.
std::string short_number(double v);

}  // namespace mg::eval
