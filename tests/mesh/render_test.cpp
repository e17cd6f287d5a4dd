// Renderer: coverage of a projected sphere, z-buffer order, heat-map ends = colour-bar ends,
// PNG round trip through stb_image, grid layout, determinism.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <unistd.h>
#include <map>
#include <string>
#include <utility>

#include "autograd/base/error.hpp"
#include "mesh/render/colormap.hpp"
#include "mesh/render/png.hpp"
#include "mesh/render/render_grid.hpp"
#include "mesh/render/render_mesh.hpp"

#define STB_IMAGE_IMPLEMENTATION
#define STB_IMAGE_STATIC
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#endif
#include <stb/stb_image.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

using namespace mg::mesh;

namespace {

// Unit icosphere: icosahedron, each triangle split in four `levels` times, vertices pushed to r = 1.
Mesh icosphere(int levels) {
  const double t = (1 + std::sqrt(5.0)) / 2;
  std::vector<Eigen::RowVector3d> v = {{-1, t, 0},  {1, t, 0},  {-1, -t, 0}, {1, -t, 0}, {0, -1, t},  {0, 1, t},
                                       {0, -1, -t}, {0, 1, -t}, {t, 0, -1},  {t, 0, 1},  {-t, 0, -1}, {-t, 0, 1}};
  std::vector<Eigen::RowVector3i> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                       {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                       {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                       {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (auto& p : v) p.normalize();
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      return mid[key] = int(v.size()) - 1;
    };
    std::vector<Eigen::RowVector3i> g;
    for (auto& tri : f) {
      int a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]), c = midpoint(tri[2], tri[0]);
      g.push_back({tri[0], a, c}), g.push_back({tri[1], b, a}), g.push_back({tri[2], c, b}), g.push_back({a, b, c});
    }
    f = g;
  }
  Mesh m;
  m.V.resize(Eigen::Index(v.size()), 3);
  m.F.resize(Eigen::Index(f.size()), 3);
  for (size_t i = 0; i < v.size(); ++i) m.V.row(Eigen::Index(i)) = v[i];
  for (size_t i = 0; i < f.size(); ++i) m.F.row(Eigen::Index(i)) = f[i];
  return m;
}

// Axis-aligned square in the plane z, side 2h centred at (cx, cy), counter-clockwise seen from +z.
void add_square(Mesh& m, double cx, double cy, double z, double h) {
  Eigen::Index n = m.V.rows(), nf = m.F.rows();
  m.V.conservativeResize(n + 4, 3);
  m.F.conservativeResize(nf + 2, 3);
  m.V.row(n) << cx - h, cy - h, z;
  m.V.row(n + 1) << cx + h, cy - h, z;
  m.V.row(n + 2) << cx + h, cy + h, z;
  m.V.row(n + 3) << cx - h, cy + h, z;
  m.F.row(nf) << int(n), int(n + 1), int(n + 2);
  m.F.row(nf + 1) << int(n), int(n + 2), int(n + 3);
}

int count_not(const Image& img, Rgb bg) {
  int n = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) n += img.at(x, y) != bg;
  return n;
}

}  // namespace

TEST_CASE("render: a unit sphere covers pi r^2 of the image (orthographic, 320x240)") {
  Mesh s = icosphere(4);  // 5120 faces
  RenderOptions o;
  o.width = 320, o.height = 240, o.supersample = 1, o.margin = 0.05;
  Image img = render_mesh(s.V, s.F, o);
  // The framing maps the projected bounding box (x/y extent of the vertices) to the height minus
  // the margins; the sphere's outline is a circle of that diameter in pixels.
  double extent =
      std::max(s.V.col(0).maxCoeff() - s.V.col(0).minCoeff(), s.V.col(1).maxCoeff() - s.V.col(1).minCoeff());
  double r_px = (1 - 2 * o.margin) * o.height / extent;  // radius: half the diameter (extent ~ 2)
  double expected = 3.14159265358979323846 * r_px * r_px;
  double got = count_not(img, o.background);
  // Tolerance: the inscribed polyhedron's outline lies at least cos(0.04) of the radius from the
  // centre (faces span < 0.08 rad at level 4): <= 0.2 % less area. Pixel centres on the boundary
  // miss or gain at most the area within 0.71 px of the outline: 2 pi r * 0.71 / (pi r^2) = 1.4 / r
  // = 1.3 % at r = 108 px. 1.5 % covers both; a wrong scale, margin or aspect misses by far more.
  INFO("covered ", got, " pixels, expected ", expected);
  CHECK(std::abs(got - expected) / expected < 0.015);
  // The disc is centred.
  double sx = 0, sy = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      if (img.at(x, y) != o.background) sx += x + 0.5, sy += y + 0.5;
  CHECK(std::abs(sx / got - 160) < 0.5);
  CHECK(std::abs(sy / got - 120) < 0.5);

  SUBCASE("perspective keeps the framing: the outline fills the height") {
    o.perspective = true;
    Image p = render_mesh(s.V, s.F, o);
    int top = -1, bottom = -1;
    for (int y = 0; y < p.height; ++y)
      if (p.at(160, y) != o.background) bottom = y, top = top < 0 ? y : top;
    CHECK(std::abs(top - o.margin * o.height) <= 1.0);
    CHECK(std::abs(bottom + 1 - (1 - o.margin) * o.height) <= 1.0);
  }
}

TEST_CASE("render: the z-buffer keeps the nearer triangle whatever the drawing order") {
  RenderOptions o;
  o.width = o.height = 64, o.supersample = 1, o.light = {0, 0, 1}, o.ambient = 0.2;
  for (int order = 0; order < 2; ++order) {
    Mesh m;
    m.V.resize(0, 3), m.F.resize(0, 3);
    // A big far square (z = 0) and a small near one (z = 1) in front of its centre.
    if (order == 0) add_square(m, 0, 0, 0, 1), add_square(m, 0, 0, 1, 0.3);
    else add_square(m, 0, 0, 1, 0.3), add_square(m, 0, 0, 0, 1);
    // Tilt the far square's normal away from the light so the two get different shades.
    for (int i = 0; i < 4; ++i) {
      Eigen::Index v = order == 0 ? i : 4 + i;
      m.V(v, 2) = -0.5 * m.V(v, 0);
    }
    Image img = render_mesh(m.V, m.F, o);
    Rgb centre = img.at(32, 32), side = img.at(6, 32);
    // Facing the headlight the near square is at full intensity; the tilted far one is darker.
    CHECK(int(centre.r) == int(o.surface.r));
    CHECK(int(side.r) < int(o.surface.r) - 10);
    CHECK(side != o.background);
  }
}

TEST_CASE("render: back faces are drawn and lit like front faces") {
  Mesh m;
  m.V.resize(0, 3), m.F.resize(0, 3);
  add_square(m, 0, 0, 0, 1);
  RenderOptions o;
  o.width = o.height = 32, o.supersample = 1;
  Image front = render_mesh(m.V, m.F, o);
  m.F.col(1).swap(m.F.col(2));  // now clockwise from the camera
  Image back = render_mesh(m.V, m.F, o);
  CHECK(front.rgb == back.rgb);
  CHECK(front.at(16, 16) != o.background);
}

TEST_CASE("render: heat map colours at the field's min and max are the colour bar's ends") {
  // Two squares facing a headlight (intensity exactly 1): the left one carries the field's minimum,
  // the right one its maximum.
  Mesh m;
  m.V.resize(0, 3), m.F.resize(0, 3);
  add_square(m, -1.2, 0, 0, 1);
  add_square(m, 1.2, 0, 0, 1);
  Eigen::VectorXd f(8);
  f << -0.5, -0.5, -0.5, -0.5, 2.5, 2.5, 2.5, 2.5;
  for (Colormap map : {Colormap::Viridis, Colormap::BlueWhiteRed}) {
    RenderOptions o;
    o.width = 400, o.height = 200, o.light = {0, 0, 1}, o.colormap = map, o.units = "mm";
    Image img = render_mesh(m.V, m.F, f, o);
    RenderLayout L = render_layout(o, true);
    REQUIRE(L.bar.height() > 10);
    CHECK(L.view.x1 <= L.bar.x0);
    int cy = (L.view.y0 + L.view.y1) / 2;
    Rgb lo = img.at(L.view.x0 + L.view.width() / 4, cy), hi = img.at(L.view.x0 + 3 * L.view.width() / 4, cy);
    Rgb bar_top = img.at((L.bar.x0 + L.bar.x1) / 2, L.bar.y0),
        bar_bottom = img.at((L.bar.x0 + L.bar.x1) / 2, L.bar.y1 - 1);
    CHECK(lo == bar_bottom);
    CHECK(hi == bar_top);
    CHECK(lo == colormap(map, 0));
    CHECK(hi == colormap(map, 1));
    CHECK(lo != hi);
    // Labels: dark text pixels above and below the bar.
    auto dark_rows = [&](int y0, int y1) {
      int n = 0;
      for (int y = std::max(0, y0); y < std::min(img.height, y1); ++y)
        for (int x = L.view.x1; x < img.width; ++x) n += img.at(x, y) == Rgb{0, 0, 0};
      return n;
    };
    CHECK(dark_rows(0, L.bar.y0) > 0);
    CHECK(dark_rows(L.bar.y1, img.height) > 0);
  }
  SUBCASE("an explicit range clamps: both squares inside [lo, hi] map between the ends") {
    RenderOptions o;
    o.width = 400, o.height = 200, o.light = {0, 0, 1}, o.range_lo = -2, o.range_hi = 4;
    Image img = render_mesh(m.V, m.F, f, o);
    RenderLayout L = render_layout(o, true);
    int cy = (L.view.y0 + L.view.y1) / 2;
    CHECK(img.at(L.view.width() / 4, cy) == colormap(o.colormap, 0.25));
    CHECK(img.at(3 * L.view.width() / 4, cy) == colormap(o.colormap, 0.75));
  }
}

TEST_CASE("render: the PNG decodes to the rendered pixels and size, output is deterministic") {
  Mesh s = icosphere(2);
  RenderOptions o;
  o.width = 97, o.height = 61, o.view = View::ThreeQuarter;
  Image img = render_mesh(s.V, s.F, s.V.col(2).eval(), o);
  std::string png = encode_png(img);
  int w = 0, h = 0, c = 0;
  unsigned char* px =
      stbi_load_from_memory(reinterpret_cast<const unsigned char*>(png.data()), int(png.size()), &w, &h, &c, 3);
  REQUIRE(px != nullptr);
  CHECK(w == 97);
  CHECK(h == 61);
  CHECK(std::equal(img.rgb.begin(), img.rgb.end(), px));
  stbi_image_free(px);
  CHECK(encode_png(render_mesh(s.V, s.F, s.V.col(2).eval(), o)) == png);

  const char* tmp = std::getenv("TMPDIR");
  std::string path = std::string(tmp ? tmp : "/tmp") + "/meshgrad-render-test-" + std::to_string(::getpid()) + ".png";
  write_png(path, img);
  unsigned char* file_px = stbi_load(path.c_str(), &w, &h, &c, 3);
  REQUIRE(file_px != nullptr);
  CHECK(w == 97);
  CHECK(std::equal(img.rgb.begin(), img.rgb.end(), file_px));
  stbi_image_free(file_px);
  std::remove(path.c_str());
  CHECK_THROWS_WITH_AS(write_png("/nonexistent-dir/x.png", img), doctest::Contains("/nonexistent-dir/x.png"),
                       mg::Error);
}

TEST_CASE("render: bad input throws naming the element") {
  Mesh s = icosphere(0);
  RenderOptions o;
  s.F(3, 1) = 99;
  CHECK_THROWS_WITH_AS(render_mesh(s.V, s.F, o), doctest::Contains("face 3"), mg::Error);
  s = icosphere(0);
  CHECK_THROWS_WITH_AS(render_mesh(s.V, s.F, Eigen::VectorXd::Zero(5), o), doctest::Contains("expected one per vertex"),
                       mg::Error);
  s.V(2, 0) = std::nan("");
  CHECK_THROWS_WITH_AS(render_mesh(s.V, s.F, o), doctest::Contains("vertex 2"), mg::Error);
  CHECK_THROWS_AS(parse_view("top"), mg::UsageError);
  CHECK_THROWS_AS(parse_colormap("jet"), mg::UsageError);
}

TEST_CASE("render: grid composer places tiles and captions") {
  std::vector<Image> tiles = {Image(30, 20, {255, 0, 0}), Image(30, 20, {0, 255, 0}), Image(20, 10, {0, 0, 255})};
  GridOptions g;
  g.cols = 2, g.pad = 4, g.text_scale = 1, g.title = "Fig";
  Image out = compose_grid(tiles, {"a", "b", "c"}, g);
  GridLayout L = grid_layout(tiles, true, g);
  CHECK(out.width == 2 * 30 + 3 * 4);
  CHECK(out.height == L.top + 2 * (20 + L.caption_h + 4));
  CHECK(out.at(L.cell(0).x0, L.cell(0).y0) == Rgb{255, 0, 0});
  CHECK(out.at(L.cell(1).x1 - 1, L.cell(1).y1 - 1) == Rgb{0, 255, 0});
  Rect c2 = L.cell(2);
  CHECK(out.at(c2.x0 + 5, c2.y0 + 5) == Rgb{0, 0, 255});  // the smaller tile is centred
  CHECK(out.at(c2.x0, c2.y0) == g.background);
  int dark = 0;
  for (int y = L.cell(0).y1; y < L.cell(0).y1 + L.caption_h; ++y)
    for (int x = L.cell(0).x0; x < L.cell(0).x1; ++x) dark += out.at(x, y) == g.text;
  CHECK(dark > 0);
  CHECK_THROWS_AS(compose_grid(tiles, {"a"}, g), mg::Error);
  CHECK_THROWS_AS(compose_grid({}, {}, g), mg::Error);
}
