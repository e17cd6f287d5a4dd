#include "mesh/render/plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>

#include "autograd/base/error.hpp"
#include "mesh/render/render_colorbar.hpp"

namespace mg::plot {

namespace {

// Bresenham, 2 px wide so that curves stay visible after the report viewer scales the PNG.
void line(mesh::Image& img, int x0, int y0, int x1, int y1, mesh::Rgb c) {
  const int dx = std::abs(x1 - x0), dy = -std::abs(y1 - y0), sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1;
  int err = dx + dy;
  for (;;) {
    mesh::fill_rect(img, {x0, y0, x0 + 2, y0 + 2}, c);
    if (x0 == x1 && y0 == y1) break;
    const int e2 = 2 * err;
    if (e2 >= dy) err += dy, x0 += sx;
    if (e2 <= dx) err += dx, y0 += sy;
  }
}

}  // namespace

mesh::Image line_plot(const std::vector<Series>& series, const PlotOptions& opt) {
  if (opt.width < 64 || opt.height < 64)
    throw Error(msg("line_plot: size ", opt.width, "x", opt.height, " below 64x64"));
  size_t n = 0;
  bool all_positive = true;
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (auto& s : series) {
    n = std::max(n, s.y.size());
    for (double v : s.y) {
      if (!std::isfinite(v)) continue;
      all_positive = all_positive && v > 0;
    }
  }
  if (n == 0) throw Error("line_plot: no data");
  const bool logy = opt.log_y && all_positive;
  auto tr = [&](double v) { return logy ? std::log10(v) : v; };
  for (auto& s : series)
    for (double v : s.y)
      if (std::isfinite(v)) lo = std::min(lo, tr(v)), hi = std::max(hi, tr(v));
  if (!(lo <= hi)) throw Error("line_plot: no finite value");
  if (hi - lo < 1e-12) lo -= 0.5, hi += 0.5;

  mesh::Image img(opt.width, opt.height);
  const int ts = opt.text_scale, th = mesh::text_height(ts);
  const mesh::Rect box{8 + mesh::text_width("0.000e+00", ts), 8 + 2 * th, opt.width - 10, opt.height - 10 - 2 * th};
  const mesh::Rgb axis{0, 0, 0}, grid{225, 225, 225};
  if (!opt.title.empty()) mesh::draw_text(img, box.x0, 4, opt.title, axis, ts);
  auto px = [&](size_t i) {
    return box.x0 + int(std::lround(n > 1 ? double(i) / double(n - 1) * (box.width() - 2) : 0));
  };
  auto py = [&](double v) { return box.y1 - 2 - int(std::lround((tr(v) - lo) / (hi - lo) * (box.height() - 2))); };
  for (int k = 0; k <= 4; ++k) {  // horizontal grid lines with their values
    const double t = lo + (hi - lo) * k / 4.0;
    const int y = box.y1 - 2 - int(std::lround(k / 4.0 * (box.height() - 2)));
    mesh::fill_rect(img, {box.x0, y, box.x1, y + 1}, grid);
    mesh::draw_text(img, 4, y - th / 2, mesh::format_label(logy ? std::pow(10.0, t) : t), axis, ts);
  }
  mesh::fill_rect(img, {box.x0, box.y0, box.x0 + 1, box.y1}, axis);
  mesh::fill_rect(img, {box.x0, box.y1 - 1, box.x1, box.y1}, axis);
  mesh::draw_text(img, box.x0, box.y1 + 3, "1", axis, ts);
  const std::string last = std::to_string(n);
  mesh::draw_text(img, box.x1 - mesh::text_width(last, ts), box.y1 + 3, last, axis, ts);
  mesh::draw_text(img, (box.x0 + box.x1 - mesh::text_width(opt.x_label, ts)) / 2, box.y1 + 3, opt.x_label, axis, ts);
  int legend_x = box.x1 - 4;
  for (auto it = series.rbegin(); it != series.rend(); ++it) {  // legend, right-aligned above the box
    legend_x -= mesh::text_width(it->name, ts) + 16;
    mesh::fill_rect(img, {legend_x, 4 + th / 2 - 1, legend_x + 10, 4 + th / 2 + 2}, it->color);
    mesh::draw_text(img, legend_x + 13, 4, it->name, axis, ts);
  }
  for (auto& s : series) {
    bool have = false;
    int x_prev = 0, y_prev = 0;
    for (size_t i = 0; i < s.y.size(); ++i) {
      if (!std::isfinite(s.y[i]) || (logy && s.y[i] <= 0)) {
        have = false;
        continue;
      }
      const int x = px(i), y = py(s.y[i]);
      if (have) line(img, x_prev, y_prev, x, y, s.color);
      else mesh::fill_rect(img, {x - 1, y - 1, x + 2, y + 2}, s.color);
      x_prev = x, y_prev = y, have = true;
    }
  }
  return img;
}

}  // namespace mg::plot
