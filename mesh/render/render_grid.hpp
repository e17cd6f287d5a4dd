#pragma once
// Figures: several renders side by side in a grid, each with a caption under it, and an optional
// title across the top. Cells are as large as the largest tile; a smaller tile is centred in its cell.
#include <string>
#include <vector>

#include "mesh/render/render_image.hpp"

namespace mg::mesh {

struct GridOptions {
  int cols = 0;        // tiles per row; 0 = all in one row
  int pad = 8;         // pixels between cells and around the grid
  int text_scale = 2;  // caption / title font scale (stb_easy_font, ~6 px per character at 1)
  std::string title;   // empty = none
  Rgb background{255, 255, 255};
  Rgb text{0, 0, 0};
};

// Layout of compose_grid's output, for callers that place more on it (and for tests).
struct GridLayout {
  int width = 0, height = 0, cell_w = 0, cell_h = 0, rows = 0, cols = 0;
  int top = 0;             // y of the first row of cells (below the title)
  int caption_h = 0;       // height of the caption band under each tile (0 without captions)
  Rect cell(int i) const;  // the tile area of tile i (row-major order)
};
GridLayout grid_layout(const std::vector<Image>& tiles, bool with_captions, const GridOptions& opt);

// captions: empty, or one per tile (an empty string leaves that tile uncaptioned).
// Throws mg::Error for no tiles or a caption count that does not match.
Image compose_grid(const std::vector<Image>& tiles, const std::vector<std::string>& captions,
                   const GridOptions& opt = {});

}  // namespace mg::mesh
