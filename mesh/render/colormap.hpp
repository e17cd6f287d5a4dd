#pragma once
// Colour maps for per-vertex scalar fields (error heat maps).
//   viridis: perceptually uniform, monotone in lightness — for non-negative quantities (errors).
//   bwr:     diverging blue-white-red (ColorBrewer RdBu, reversed) — for signed quantities.
// Both are piecewise-linear through fixed stops, so a value maps to the same RGB on every machine.
#include <string>

namespace mg::mesh {

struct Rgb {
  unsigned char r = 0, g = 0, b = 0;
  bool operator==(const Rgb& o) const { return r == o.r && g == o.g && b == o.b; }
  bool operator!=(const Rgb& o) const { return !(*this == o); }
};

enum class Colormap { Viridis, BlueWhiteRed };

// t in [0, 1] (clamped; NaN maps to 0): 0 is the low end of the bar, 1 the high end.
Rgb colormap(Colormap map, double t);

// "viridis" or "bwr"; anything else throws mg::UsageError naming the accepted names.
Colormap parse_colormap(const std::string& name);

}  // namespace mg::mesh
