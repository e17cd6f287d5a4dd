#pragma once
// Line plots (training curves) on the renderer's Image, for report figures.
//   Image img = line_plot({{"train", train, {31, 119, 180}}, {"val", val, {255, 127, 14}}}, opt);
// x is the sample index (epoch); y is linear, or log10 when opt.log_y and every value is > 0.
// Non-finite values are skipped (the line breaks there).
#include <string>
#include <vector>

#include "mesh/render/render_image.hpp"

namespace mg::plot {

struct Series {
  std::string name;
  std::vector<double> y;
  mesh::Rgb color;
};

struct PlotOptions {
  int width = 480, height = 320;
  std::string title, x_label = "epoch";
  bool log_y = true;
  int text_scale = 1;
};

// Throws mg::Error when every series is empty or the size is below 64 x 64.
mesh::Image line_plot(const std::vector<Series>& series, const PlotOptions& opt = {});

}  // namespace mg::plot
