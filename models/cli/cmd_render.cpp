// meshgrad render: one mesh -> one PNG, optionally with a per-vertex scalar field as a heat map.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "autograd/base/error.hpp"
#include "autograd/base/npy.hpp"
#include "mesh/io.hpp"
#include "mesh/render/png.hpp"
#include "mesh/render/render_mesh.hpp"
#include "models/cli/args.hpp"

// A namespace of its own: the CLI is compiled as one unity file (models/CMakeLists.txt).
namespace cmd_render {
namespace {

const char* kUsage =
    "usage: meshgrad render MESH --out X.png [--field F.npy] [--size WxH] [--view front|three-quarter|side]\n"
    "                       [--units mm] [--range lo,hi] [--colormap viridis|bwr] [--perspective] [--quiet]\n"
    "Draws MESH (obj, off, ply) shaded with one fixed light, framed to fill the image (docs/renderer.md).\n"
    "  --field F.npy   per-vertex values, shape (#V,) or (#V, 1), drawn as a heat map with a colour bar\n"
    "  --size WxH      image size in pixels (default 512x512)\n"
    "  --view V        front (default), three-quarter (35 degrees about y) or side (90 degrees)\n"
    "  --units U       printed under the colour bar        --range lo,hi  colour range (default: the field's min,max)\n"
    "  --colormap C    viridis (default) or bwr (diverging) --perspective  perspective instead of orthographic\n";

// "lo,hi" or "WxH": two numbers separated by sep.
std::pair<double, double> parse_pair(const std::string& option, const std::string& v, char sep) {
  auto at = v.find(sep);
  auto bad = [&] {
    return mg::UsageError(
        mg::msg("meshgrad render: ", option, " expects two numbers as A", sep, "B, got '", mg::printable(v), "'"));
  };
  if (at == std::string::npos || at == 0 || at + 1 == v.size()) throw bad();
  std::string a = v.substr(0, at), b = v.substr(at + 1);
  char *ea = nullptr, *eb = nullptr;
  double x = std::strtod(a.c_str(), &ea), y = std::strtod(b.c_str(), &eb);
  if (*ea != '\0' || *eb != '\0') throw bad();
  return {x, y};
}

int run(int argc, char** argv) {
  mg::cli::Args a(argc, argv, kUsage);
  if (a.help()) return 0;
  std::string out = a.required("--out");
  std::string field_path = a.get("--field", "");
  mg::mesh::RenderOptions o;
  if (a.has("--size")) {
    auto [w, h] = parse_pair("--size", a.get("--size", ""), 'x');
    if (w != int(w) || h != int(h) || w < 16 || h < 16 || w > 8192 || h > 8192)
      throw mg::UsageError(mg::msg("meshgrad render: --size expects integers 16..8192 as WxH, got ", w, "x", h));
    o.width = int(w), o.height = int(h);
  }
  o.view = mg::mesh::parse_view(a.get("--view", "front"));
  o.units = a.get("--units", "");
  if (a.has("--range")) {
    auto [lo, hi] = parse_pair("--range", a.get("--range", ""), ',');
    if (!(lo < hi)) throw mg::UsageError(mg::msg("meshgrad render: --range expects lo < hi, got ", lo, ",", hi));
    o.range_lo = lo, o.range_hi = hi;
  }
  o.colormap = mg::mesh::parse_colormap(a.get("--colormap", "viridis"));
  o.perspective = a.flag("--perspective");
  bool quiet = a.flag("--quiet");
  auto files = a.positionals();
  a.finish();
  if (files.size() != 1)
    throw mg::UsageError(mg::msg("meshgrad render: expected one MESH file, got ", files.size(), "\n", kUsage));

  mg::mesh::Mesh mesh = mg::mesh::read_mesh(files[0]);
  mg::mesh::Image img;
  if (field_path.empty()) {
    img = mg::mesh::render_mesh(mesh.V, mesh.F, o);
  } else {
    auto f = mg::read_npy<double>(field_path);
    bool column = f.shape.size() == 1 || (f.shape.size() == 2 && f.shape[1] == 1);
    if (!column || f.shape[0] != mesh.V.rows())
      throw mg::Error(mg::msg(field_path, ": shape ", mg::shape_string(f.shape), " but expected (", mesh.V.rows(),
                              ",) — one value per vertex of ", files[0]));
    Eigen::VectorXd field = Eigen::Map<const Eigen::VectorXd>(f.data.data(), Eigen::Index(f.data.size()));
    for (Eigen::Index i = 0; i < field.size(); ++i)
      if (!std::isfinite(field[i])) throw mg::Error(mg::msg(field_path, ": value ", i, " is not finite"));
    img = mg::mesh::render_mesh(mesh.V, mesh.F, field, o);
  }
  mg::mesh::write_png(out, img);
  if (!quiet)
    std::printf("rendered %s (%lld vertices, %lld faces) -> %s (%dx%d)\n", files[0].c_str(), (long long)mesh.V.rows(),
                (long long)mesh.F.rows(), out.c_str(), img.width, img.height);
  return 0;
}

mg::cli::Command reg{"render", "draw a mesh (optionally a per-vertex field as a heat map) to a PNG", run};

}  // namespace
}  // namespace cmd_render
