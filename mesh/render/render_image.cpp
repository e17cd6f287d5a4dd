#include "mesh/render/render_image.hpp"

#include <algorithm>
#include <cmath>

#include "autograd/base/error.hpp"

#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wsign-compare"
#endif
#include <stb/stb_easy_font.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

namespace mg::mesh {

Image::Image(int w, int h, Rgb fill) : width(w), height(h) {
  if (w <= 0 || h <= 0 || w > 16384 || h > 16384)
    throw Error(msg("image size ", w, "x", h, ": expected 1..16384 pixels per side"));
  rgb.resize(size_t(w) * size_t(h) * 3);
  for (size_t i = 0; i < rgb.size(); i += 3) rgb[i] = fill.r, rgb[i + 1] = fill.g, rgb[i + 2] = fill.b;
}

void fill_rect(Image& img, Rect r, Rgb c) {
  int x0 = std::max(r.x0, 0), x1 = std::min(r.x1, img.width);
  int y0 = std::max(r.y0, 0), y1 = std::min(r.y1, img.height);
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) img.set(x, y, c);
}

void blit(Image& dst, const Image& src, int x, int y) {
  for (int sy = 0; sy < src.height; ++sy) {
    int dy = y + sy;
    if (dy < 0 || dy >= dst.height) continue;
    for (int sx = 0; sx < src.width; ++sx) {
      int dx = x + sx;
      if (dx >= 0 && dx < dst.width) dst.set(dx, dy, src.at(sx, sy));
    }
  }
}

namespace {

std::string printable(const std::string& text) {
  std::string s;
  for (char ch : text)
    if (ch >= 32 && ch < 127) s.push_back(ch);
  return s;
}

}  // namespace

int text_width(const std::string& text, int scale) {
  std::string s = printable(text);
  if (s.empty()) return 0;
  return stb_easy_font_width(s.data()) * std::max(scale, 1);
}

int text_height(int scale) { return 10 * std::max(scale, 1); }

void draw_text(Image& img, int x, int y, const std::string& text, Rgb c, int scale) {
  std::string s = printable(text);
  if (s.empty()) return;
  scale = std::max(scale, 1);
  // stb_easy_font emits 4 vertices of 16 bytes per rectangle, ~270 bytes per character.
  std::vector<char> buf(s.size() * 400 + 64);
  int quads = stb_easy_font_print(0, 0, s.data(), nullptr, buf.data(), int(buf.size()));
  for (int q = 0; q < quads; ++q) {
    const float* v0 = reinterpret_cast<const float*>(buf.data() + size_t(q) * 64);
    const float* v2 = reinterpret_cast<const float*>(buf.data() + size_t(q) * 64 + 32);
    // Vertices are on the integer grid at scale 1; rounding keeps every glyph the same shape.
    Rect r{x + int(std::lround(v0[0])) * scale, y + int(std::lround(v0[1])) * scale,
           x + int(std::lround(v2[0])) * scale, y + int(std::lround(v2[1])) * scale};
    if (r.x1 < r.x0) std::swap(r.x0, r.x1);
    if (r.y1 < r.y0) std::swap(r.y0, r.y1);
    fill_rect(img, r, c);
  }
}

}  // namespace mg::mesh
