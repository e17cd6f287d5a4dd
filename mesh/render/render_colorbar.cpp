#include "mesh/render/render_colorbar.hpp"

#include <cstdio>

namespace mg::mesh {

std::string format_label(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v == 0 ? 0.0 : v);
  return buf;
}

void draw_colorbar(Image& img, Rect bar, Colormap map, double lo, double hi, const std::string& units, int text_scale,
                   Rgb text_color) {
  const int h = bar.height();
  if (h <= 0 || bar.width() <= 0) return;
  for (int y = bar.y0; y < bar.y1; ++y) {
    double t = h == 1 ? 1.0 : double(bar.y1 - 1 - y) / double(h - 1);
    fill_rect(img, {bar.x0, y, bar.x1, y + 1}, colormap(map, t));
  }
  const int th = text_height(text_scale), gap = 2 * text_scale;
  auto centred = [&](const std::string& s, int y) {
    int x = (bar.x0 + bar.x1) / 2 - text_width(s, text_scale) / 2;
    draw_text(img, x, y, s, text_color, text_scale);
  };
  centred(format_label(hi), bar.y0 - gap - th);
  centred(format_label(lo), bar.y1 + gap);
  if (!units.empty()) centred(units, bar.y1 + 2 * gap + th);
}

}  // namespace mg::mesh
