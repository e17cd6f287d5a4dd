#include "mesh/render/colormap.hpp"

#include <cmath>

#include "autograd/base/error.hpp"

namespace mg::mesh {

namespace {

// matplotlib's viridis sampled at 9 equally spaced points (0, 1/8, ..., 1).
constexpr unsigned kViridis[] = {0x440154, 0x472d7b, 0x3b528b, 0x2c728e, 0x21918c,
                                 0x28ae80, 0x5ec962, 0xaddc30, 0xfde725};
// ColorBrewer RdBu (9 classes), reversed so that low = blue, middle = near-white, high = red.
constexpr unsigned kBwr[] = {0x2166ac, 0x4393c3, 0x92c5de, 0xd1e5f0, 0xf7f7f7, 0xfddbc7, 0xf4a582, 0xd6604d, 0xb2182b};

Rgb lerp_stops(const unsigned* stops, int n, double t) {
  if (!(t > 0)) t = 0;  // also NaN
  if (t > 1) t = 1;
  double x = t * (n - 1);
  int i = int(std::floor(x));
  if (i >= n - 1) i = n - 2;
  double w = x - i;
  auto channel = [&](int shift) {
    double a = (stops[i] >> shift) & 0xff, b = (stops[i + 1] >> shift) & 0xff;
    return (unsigned char)std::lround(a + w * (b - a));
  };
  return {channel(16), channel(8), channel(0)};
}

}  // namespace

Rgb colormap(Colormap map, double t) {
  if (map == Colormap::BlueWhiteRed) return lerp_stops(kBwr, 9, t);
  return lerp_stops(kViridis, 9, t);
}

Colormap parse_colormap(const std::string& name) {
  if (name == "viridis") return Colormap::Viridis;
  if (name == "bwr") return Colormap::BlueWhiteRed;
  throw UsageError(msg("colormap '", name, "': expected viridis or bwr"));
}

}  // namespace mg::mesh
