// report.html: the figures' meshes as base64 typed arrays for the three.js viewer of the page
// template, and report.md's text rendered as HTML (evaluate.hpp).
#include <algorithm>
#include <map>

#include "autograd/base/error.hpp"
#include "mesh/render/colormap.hpp"
#include "models/eval/evaluate.hpp"
#include "models/eval/evaluate_figure_meshes.hpp"
#include "models/eval/evaluate_html_markdown.hpp"

namespace mg::eval {

namespace {

using json = nlohmann::json;

// The sections with a 3D view: the ones of the PNG figures that compare meshes and errors. The
// interpolation grid (25 meshes) stays a PNG, which keeps the demo's page near 2 MB.
const char* const kHtmlSections[] = {"decomposition", "reconstruction_error", "transfer"};

// Colour-bar stops sampled from the figures' colour map, so the bar and the vertices agree.
constexpr int kBarStops = 17;

std::string base64(const void* data, size_t n) {
  static const char* tab = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  const auto* p = static_cast<const unsigned char*>(data);
  std::string out;
  out.reserve((n + 2) / 3 * 4);
  for (size_t i = 0; i < n; i += 3) {
    const unsigned v =
        unsigned(p[i]) << 16 | (i + 1 < n ? unsigned(p[i + 1]) << 8 : 0u) | (i + 2 < n ? unsigned(p[i + 2]) : 0u);
    out += tab[v >> 18 & 63];
    out += tab[v >> 12 & 63];
    out += i + 1 < n ? tab[v >> 6 & 63] : '=';
    out += i + 2 < n ? tab[v & 63] : '=';
  }
  return out;
}

// Positions as little-endian float32 (x0 y0 z0 x1 ...), the layout of a Float32Array on every
// browser platform.
std::string positions_b64(const mesh::Vertices& V) {
  const Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor> f = V.cast<float>();
  return base64(f.data(), size_t(f.size()) * sizeof(float));
}

// Per-vertex sRGB bytes of the error on 0..hi, through the PNG figures' colour map.
std::string colours_b64(const Eigen::VectorXd& err, double hi) {
  std::vector<unsigned char> rgb(size_t(err.size()) * 3);
  for (Eigen::Index v = 0; v < err.size(); ++v) {
    const mesh::Rgb c = mesh::colormap(mesh::Colormap::Viridis, err[v] / std::max(hi, 1e-9));
    rgb[size_t(v) * 3] = c.r;
    rgb[size_t(v) * 3 + 1] = c.g;
    rgb[size_t(v) * 3 + 2] = c.b;
  }
  return base64(rgb.data(), rgb.size());
}

// The page's data: one shared face array, a pool of distinct position arrays (the transfer
// figure repeats its target), and per section the tiles that reference them.
json page_data(const FigureMeshes& figures, const HtmlAssets& assets) {
  std::vector<uint32_t> idx(size_t(figures.faces.rows()) * 3);
  for (Eigen::Index f = 0; f < figures.faces.rows(); ++f)
    for (int c = 0; c < 3; ++c) idx[size_t(f) * 3 + size_t(c)] = uint32_t(figures.faces(f, c));
  json bar = json::array();
  for (int i = 0; i < kBarStops; ++i) {
    const mesh::Rgb c = mesh::colormap(mesh::Colormap::Viridis, double(i) / (kBarStops - 1));
    bar.push_back({c.r, c.g, c.b});
  }
  json d = {{"three_version", std::string(assets.three_version)},
            {"faces", base64(idx.data(), idx.size() * 4)},
            {"colorbar", bar},
            {"positions", json::array()},
            {"sections", json::array()}};
  std::map<std::string, int> pool;
  for (const FigureSection& s : figures.sections) {
    if (std::find_if(std::begin(kHtmlSections), std::end(kHtmlSections), [&](const char* k) { return s.key == k; }) ==
        std::end(kHtmlSections))
      continue;
    json tiles = json::array();
    for (const FigureTile& t : s.tiles) {
      if (t.V.rows() == 0) throw Error(msg("report.html: section ", s.key, " has an empty mesh (", t.caption, ")"));
      std::string pos = positions_b64(t.V);
      auto [it, fresh] = pool.emplace(std::move(pos), int(pool.size()));
      if (fresh) d["positions"].push_back(it->first);
      json tile = {{"caption", t.caption}, {"mesh", it->second}};
      if (t.error.size()) {
        tile["colors"] = colours_b64(t.error, s.error_hi);
        tile["mean_error"] = t.error.mean();
        tile["max_error"] = t.error.maxCoeff();
      }
      tiles.push_back(tile);
    }
    d["sections"].push_back(
        {{"key", s.key}, {"title", s.title}, {"cols", s.cols}, {"error_hi", s.error_hi}, {"tiles", tiles}});
  }
  return d;
}

// The template's @MESHGRAD_NAME@ placeholders replaced in one pass, so text put in (a caption, a
// run directory) is never scanned again. Every placeholder must occur exactly once.
std::string fill(std::string_view page, const std::map<std::string, std::string>& values) {
  std::string out;
  std::map<std::string, int> used;
  size_t at = 0;
  while (true) {
    const size_t open = page.find("@MESHGRAD_", at);
    if (open == std::string_view::npos) break;
    const size_t close = page.find('@', open + 1);
    if (close == std::string_view::npos) break;
    const std::string name(page.substr(open + 1, close - open - 1));
    const auto it = values.find(name);
    if (it == values.end()) throw Error(msg("report.html template: unknown placeholder @", name, "@"));
    out.append(page.substr(at, open - at));
    out += it->second;
    ++used[name];
    at = close + 1;
  }
  out.append(page.substr(at));
  for (auto& [name, v] : values)
    if (used[name] != 1)
      throw Error(msg("report.html template: placeholder @", name, "@ occurs ", used[name], " times, expected once"));
  return out;
}

}  // namespace

std::string render_html_report(const FigureMeshes& figures, const std::string& report_md, const HtmlAssets& assets) {
  if (assets.page.empty() || assets.three_module.empty() || assets.orbit_controls.empty())
    throw Error("report.html: the build's page template or three.js is empty (cmake/ThreeJs.cmake)");
  // "</" inside a <script> element would end it early; "<\/" is the same JSON string.
  std::string data = page_data(figures, assets).dump();
  for (size_t at = data.find("</"); at != std::string::npos; at = data.find("</", at + 3)) data.replace(at, 2, "<\\/");
  const std::string js = "data:text/javascript;base64,";
  return fill(assets.page,
              {{"MESHGRAD_DATA", data},
               {"MESHGRAD_REPORT", markdown_to_html(report_md)},
               {"MESHGRAD_THREE_VERSION", std::string(assets.three_version)},
               {"MESHGRAD_THREE_URL", js + base64(assets.three_module.data(), assets.three_module.size())},
               {"MESHGRAD_ORBIT_URL", js + base64(assets.orbit_controls.data(), assets.orbit_controls.size())}});
}

}  // namespace mg::eval
