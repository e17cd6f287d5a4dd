#include "mesh/render/render_grid.hpp"

#include <algorithm>

#include "autograd/base/error.hpp"

namespace mg::mesh {

Rect GridLayout::cell(int i) const {
  int r = i / cols, c = i % cols;
  int pad = (width - cols * cell_w) / (cols + 1);
  int x = pad + c * (cell_w + pad), y = top + r * (cell_h + caption_h + pad);
  return {x, y, x + cell_w, y + cell_h};
}

GridLayout grid_layout(const std::vector<Image>& tiles, bool with_captions, const GridOptions& opt) {
  if (tiles.empty()) throw Error("compose_grid: no tiles");
  if (opt.pad < 0 || opt.text_scale < 1)
    throw Error(
        msg("compose_grid: pad ", opt.pad, ", text_scale ", opt.text_scale, ": expected pad >= 0, text_scale >= 1"));
  GridLayout g;
  const int n = int(tiles.size());
  g.cols = opt.cols > 0 ? std::min(opt.cols, n) : n;
  g.rows = (n + g.cols - 1) / g.cols;
  for (const Image& t : tiles) g.cell_w = std::max(g.cell_w, t.width), g.cell_h = std::max(g.cell_h, t.height);
  const int th = text_height(opt.text_scale);
  g.caption_h = with_captions ? th + opt.pad : 0;
  g.top = opt.pad + (opt.title.empty() ? 0 : th + opt.pad);
  g.width = g.cols * g.cell_w + (g.cols + 1) * opt.pad;
  g.height = g.top + g.rows * (g.cell_h + g.caption_h + opt.pad);
  return g;
}

Image compose_grid(const std::vector<Image>& tiles, const std::vector<std::string>& captions, const GridOptions& opt) {
  if (!captions.empty() && captions.size() != tiles.size())
    throw Error(
        msg("compose_grid: ", captions.size(), " captions for ", tiles.size(), " tiles, expected one per tile"));
  const GridLayout g = grid_layout(tiles, !captions.empty(), opt);
  Image out(g.width, g.height, opt.background);
  if (!opt.title.empty())
    draw_text(out, (g.width - text_width(opt.title, opt.text_scale)) / 2, opt.pad, opt.title, opt.text, opt.text_scale);
  for (int i = 0; i < int(tiles.size()); ++i) {
    Rect c = g.cell(i);
    const Image& t = tiles[size_t(i)];
    blit(out, t, c.x0 + (g.cell_w - t.width) / 2, c.y0 + (g.cell_h - t.height) / 2);
    if (!captions.empty() && !captions[size_t(i)].empty()) {
      const std::string& s = captions[size_t(i)];
      draw_text(out, c.x0 + (g.cell_w - text_width(s, opt.text_scale)) / 2, c.y1 + opt.pad / 2, s, opt.text,
                opt.text_scale);
    }
  }
  return out;
}

}  // namespace mg::mesh
