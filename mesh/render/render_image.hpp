#pragma once
// An 8-bit RGB raster and the two drawing primitives figures need: filled rectangles and text.
// Text uses stb_easy_font (an ASCII bitmap font built from rectangles, ~6 px per character and
// 7 px cap height at scale 1), drawn at an integer scale so it stays crisp.
#include <string>
#include <vector>

#include "mesh/render/colormap.hpp"

namespace mg::mesh {

struct Image {
  int width = 0, height = 0;
  std::vector<unsigned char> rgb;  // height rows of width pixels, 3 bytes each, top row first

  Image() = default;
  Image(int w, int h, Rgb fill = {255, 255, 255});
  Rgb at(int x, int y) const {
    const unsigned char* p = &rgb[(size_t(y) * size_t(width) + size_t(x)) * 3];
    return {p[0], p[1], p[2]};
  }
  void set(int x, int y, Rgb c) {
    unsigned char* p = &rgb[(size_t(y) * size_t(width) + size_t(x)) * 3];
    p[0] = c.r, p[1] = c.g, p[2] = c.b;
  }
};

// Pixels [x0, x1) x [y0, y1), clipped to the image.
struct Rect {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  int width() const { return x1 - x0; }
  int height() const { return y1 - y0; }
};

void fill_rect(Image& img, Rect r, Rgb c);

// Copies src with its top-left corner at (x, y), clipped to dst.
void blit(Image& dst, const Image& src, int x, int y);

// Size in pixels of text drawn at an integer scale (>= 1). Non-ASCII bytes draw as nothing.
int text_width(const std::string& text, int scale);
int text_height(int scale);  // one line, cap height plus descender

// Draws one line of text with its top-left corner at (x, y), clipped to the image.
void draw_text(Image& img, int x, int y, const std::string& text, Rgb c, int scale);

}  // namespace mg::mesh
