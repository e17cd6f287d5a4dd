#pragma once
// The colour bar beside a heat map: a vertical gradient (hi at the top), the hi label above it, the
// lo label below it, and the units under that. Labels use 3 significant digits ("%.3g").
#include <string>

#include "mesh/render/colormap.hpp"
#include "mesh/render/render_image.hpp"

namespace mg::mesh {

// Row y of `bar` gets colormap(map, t) with t = 1 at bar.y0 and t = 0 at bar.y1 - 1, so the two end
// rows are exactly the colours of range_hi and range_lo.
void draw_colorbar(Image& img, Rect bar, Colormap map, double lo, double hi, const std::string& units, int text_scale,
                   Rgb text_color = {0, 0, 0});

// "%.3g" of v, with "-0" printed as "0".
std::string format_label(double v);

}  // namespace mg::mesh
