#include "mesh/render/render_mesh.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "autograd/base/error.hpp"
#include "mesh/render/render_colorbar.hpp"

namespace mg::mesh {

View parse_view(const std::string& name) {
  if (name == "front") return View::Front;
  if (name == "three-quarter") return View::ThreeQuarter;
  if (name == "side") return View::Side;
  throw UsageError(msg("view '", name, "': expected front, three-quarter or side"));
}

Eigen::Matrix3d view_rotation(View view) {
  const double pi = 3.14159265358979323846;
  double deg = view == View::Front ? 0 : view == View::ThreeQuarter ? 35 : 90;
  return Eigen::AngleAxisd(deg * pi / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
}

RenderLayout render_layout(const RenderOptions& opt, bool with_field) {
  RenderLayout L;
  L.text_scale = std::max(1, std::min(opt.width, opt.height) / 256);
  L.view = {0, 0, opt.width, opt.height};
  if (!with_field || !opt.colorbar) return L;
  const int s = L.text_scale, th = text_height(s);
  // Wide enough for a 9-character label such as "-1.23e+03" or "0.000123".
  int strip = std::max(opt.width / 6, 9 * 6 * s + 8 * s);
  strip = std::min(strip, opt.width / 2);
  L.view.x1 = opt.width - strip;
  int cx = L.view.x1 + strip / 2, bw = 8 * s;
  L.bar = {cx - bw / 2, opt.height / 10 + th + 2 * s, cx - bw / 2 + bw, opt.height - opt.height / 10 - 2 * th - 4 * s};
  if (L.bar.y1 <= L.bar.y0) L.bar = {};
  return L;
}

namespace {

void check_inputs(const Vertices& V, const Faces& F, const RenderOptions& opt) {
  if (V.rows() == 0 || F.rows() == 0)
    throw Error(msg("render_mesh: empty mesh (", V.rows(), " vertices, ", F.rows(), " faces)"));
  for (Eigen::Index i = 0; i < V.rows(); ++i)
    if (!V.row(i).allFinite()) throw Error(msg("render_mesh: vertex ", i, " has a non-finite coordinate"));
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (F(f, k) < 0 || F(f, k) >= V.rows())
        throw Error(msg("render_mesh: face ", f, " refers to vertex ", F(f, k), ", expected 0..", V.rows() - 1));
  if (opt.width < 1 || opt.height < 1 || opt.width > 16384 || opt.height > 16384)
    throw Error(msg("render_mesh: size ", opt.width, "x", opt.height, ", expected 1..16384 per side"));
  if (opt.supersample < 1 || opt.supersample > 8)
    throw Error(msg("render_mesh: supersample ", opt.supersample, ", expected 1..8"));
  if (!(opt.margin >= 0 && opt.margin < 0.5))
    throw Error(msg("render_mesh: margin ", opt.margin, ", expected [0, 0.5)"));
  if (opt.perspective && !(opt.fov_deg > 0 && opt.fov_deg < 170))
    throw Error(msg("render_mesh: fov_deg ", opt.fov_deg, ", expected (0, 170)"));
  if (!(opt.ambient >= 0 && opt.ambient <= 1) || !(opt.field_ambient >= 0 && opt.field_ambient <= 1))
    throw Error(msg("render_mesh: ambient ", opt.ambient, " / field_ambient ", opt.field_ambient, ", expected [0, 1]"));
  if (!(opt.light.norm() > 0) || !opt.light.allFinite()) throw Error("render_mesh: light direction must be non-zero");
}

// Everything the rasteriser needs per vertex, in supersampled viewport pixels.
struct Projection {
  std::vector<double> x, y;  // pixel coordinates, y down
  std::vector<double> key;   // depth key, linear in screen space, larger = nearer (z or 1/w)
  std::vector<double> invw;  // 1/w for perspective-correct attributes (1 for orthographic)
  Vertices N;                // unit vertex normals in the view frame
};

Projection project(const Vertices& V, const Faces& F, const RenderOptions& opt, int w2, int h2, double ss) {
  const Eigen::Index n = V.rows();
  Eigen::Matrix3d R = opt.use_rotation ? opt.rotation : view_rotation(opt.view);
  Eigen::RowVector3d lo = V.colwise().minCoeff(), hi = V.colwise().maxCoeff();
  Eigen::RowVector3d c = 0.5 * (lo + hi);
  Vertices P = (V.rowwise() - c) * R.transpose();  // p = R (v - c), the view frame

  Projection pr;
  pr.x.resize(n), pr.y.resize(n), pr.key.resize(n), pr.invw.resize(n);
  std::vector<double> qx(n), qy(n);
  double dist = 0;
  if (opt.perspective) {
    double rho = P.rowwise().norm().maxCoeff();
    if (rho == 0) rho = 1;
    dist = rho / std::sin(0.5 * opt.fov_deg * 3.14159265358979323846 / 180);  // sphere fits the cone
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    double w = opt.perspective ? dist - P(i, 2) : 1.0;
    qx[i] = P(i, 0) / w, qy[i] = P(i, 1) / w;
    pr.invw[i] = 1 / w;
    pr.key[i] = opt.perspective ? 1 / w : P(i, 2);
  }
  // Frame the projected bounding box of the vertices the faces use.
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      int v = F(f, k);
      x0 = std::min(x0, qx[v]), x1 = std::max(x1, qx[v]), y0 = std::min(y0, qy[v]), y1 = std::max(y1, qy[v]);
    }
  double availw = w2 * (1 - 2 * opt.margin), availh = h2 * (1 - 2 * opt.margin);
  double ex = x1 - x0, ey = y1 - y0;
  double s = ex > 0 && ey > 0 ? std::min(availw / ex, availh / ey) : ex > 0 ? availw / ex : ey > 0 ? availh / ey : ss;
  double mx = 0.5 * (x0 + x1), my = 0.5 * (y0 + y1);
  for (Eigen::Index i = 0; i < n; ++i) {
    pr.x[i] = 0.5 * w2 + s * (qx[i] - mx);
    pr.y[i] = 0.5 * h2 - s * (qy[i] - my);
  }
  // Area-weighted vertex normals (the cross product's length is twice the area).
  pr.N = Vertices::Zero(n, 3);
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    Eigen::RowVector3d a = P.row(F(f, 0)), b = P.row(F(f, 1)), d = P.row(F(f, 2));
    Eigen::RowVector3d fn = (b - a).cross(d - a);
    for (int k = 0; k < 3; ++k) pr.N.row(F(f, k)) += fn;
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    double len = pr.N.row(i).norm();
    if (len > 0) pr.N.row(i) /= len;
  }
  return pr;
}

// Nearest triangle per sample: face id (-1 = background) and screen-space barycentrics l1, l2.
struct Fragments {
  std::vector<int> face;
  std::vector<double> l1, l2;
};

Fragments rasterize(const Faces& F, const Projection& pr, int w2, int h2) {
  const size_t npx = size_t(w2) * size_t(h2);
  Fragments fr;
  fr.face.assign(npx, -1), fr.l1.assign(npx, 0), fr.l2.assign(npx, 0);
  std::vector<double> depth(npx, -std::numeric_limits<double>::infinity());
  const int nf = int(F.rows());
  const int band = 16, nbands = (h2 + band - 1) / band;
  // Each band of rows sees every triangle in index order, so the result is the serial one.
#pragma omp parallel for schedule(static)
  for (int b = 0; b < nbands; ++b) {
    const int ylo = b * band, yhi = std::min(h2, ylo + band);
    for (int f = 0; f < nf; ++f) {
      const int i0 = F(f, 0), i1 = F(f, 1), i2 = F(f, 2);
      const double ax = pr.x[i0], ay = pr.y[i0], bx = pr.x[i1], by = pr.y[i1], cx = pr.x[i2], cy = pr.y[i2];
      double fy0 = std::min({ay, by, cy}), fy1 = std::max({ay, by, cy});
      int py0 = std::max(ylo, int(std::ceil(fy0 - 0.5))), py1 = std::min(yhi - 1, int(std::floor(fy1 - 0.5)));
      if (py0 > py1) continue;
      double area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);
      if (!(std::abs(area) > 1e-12)) continue;  // degenerate on screen: seen edge-on
      int px0 = std::max(0, int(std::ceil(std::min({ax, bx, cx}) - 0.5)));
      int px1 = std::min(w2 - 1, int(std::floor(std::max({ax, bx, cx}) - 0.5)));
      const double inv = 1 / area, k0 = pr.key[i0], k1 = pr.key[i1], k2 = pr.key[i2];
      for (int py = py0; py <= py1; ++py) {
        const double sy = py + 0.5;
        for (int px = px0; px <= px1; ++px) {
          const double sx = px + 0.5;
          double l1 = ((sx - ax) * (cy - ay) - (sy - ay) * (cx - ax)) * inv;  // weight of vertex 1
          double l2 = ((bx - ax) * (sy - ay) - (by - ay) * (sx - ax)) * inv;  // weight of vertex 2
          double l0 = 1 - l1 - l2;
          if (l0 < 0 || l1 < 0 || l2 < 0) continue;
          double key = l0 * k0 + l1 * k1 + l2 * k2;
          size_t p = size_t(py) * size_t(w2) + size_t(px);
          if (key > depth[p]) depth[p] = key, fr.face[p] = f, fr.l1[p] = l1, fr.l2[p] = l2;
        }
      }
    }
  }
  return fr;
}

Image render_impl(const Vertices& V, const Faces& F, const Eigen::VectorXd* field, const RenderOptions& opt) {
  check_inputs(V, F, opt);
  double lo = opt.range_lo, hi = opt.range_hi;
  if (field) {
    if (field->size() != V.rows())
      throw Error(msg("render_mesh: field has ", field->size(), " values, expected one per vertex (", V.rows(), ")"));
    for (Eigen::Index i = 0; i < field->size(); ++i)
      if (!std::isfinite((*field)[i])) throw Error(msg("render_mesh: field value ", i, " is not finite"));
    if (!std::isfinite(lo) || !std::isfinite(hi) || lo > hi)
      throw Error(msg("render_mesh: range ", lo, ",", hi, ": expected finite lo <= hi"));
    if (lo == hi) lo = field->minCoeff(), hi = field->maxCoeff();
  }
  const RenderLayout L = render_layout(opt, field != nullptr);
  const int ss = opt.supersample, w2 = L.view.width() * ss, h2 = L.view.height() * ss;
  const Projection pr = project(V, F, opt, w2, h2, ss);
  const Fragments fr = rasterize(F, pr, w2, h2);
  const Eigen::Vector3d light = opt.light.normalized();
  const double ambient = field ? opt.field_ambient : opt.ambient;

  Image img(opt.width, opt.height, opt.background);
  const Rgb bg = opt.background;
#pragma omp parallel for schedule(static)
  for (int y = 0; y < L.view.height(); ++y) {
    for (int x = 0; x < L.view.width(); ++x) {
      double acc[3] = {0, 0, 0};
      for (int sy = 0; sy < ss; ++sy)
        for (int sx = 0; sx < ss; ++sx) {
          size_t p = size_t(y * ss + sy) * size_t(w2) + size_t(x * ss + sx);
          int f = fr.face[p];
          if (f < 0) {
            acc[0] += bg.r, acc[1] += bg.g, acc[2] += bg.b;
            continue;
          }
          const int i0 = F(f, 0), i1 = F(f, 1), i2 = F(f, 2);
          // Perspective-correct weights: screen-space barycentrics over w, renormalised.
          double m0 = (1 - fr.l1[p] - fr.l2[p]) * pr.invw[i0], m1 = fr.l1[p] * pr.invw[i1], m2 = fr.l2[p] * pr.invw[i2];
          const double msum = m0 + m1 + m2;
          m0 /= msum, m1 /= msum, m2 /= msum;
          Eigen::Vector3d n = (m0 * pr.N.row(i0) + m1 * pr.N.row(i1) + m2 * pr.N.row(i2)).transpose();
          // Screen y points down, so a triangle seen counter-clockwise (its front) has negative area here.
          double area = (pr.x[i1] - pr.x[i0]) * (pr.y[i2] - pr.y[i0]) - (pr.y[i1] - pr.y[i0]) * (pr.x[i2] - pr.x[i0]);
          if (area > 0) n = -n;
          double len = n.norm();
          double lambert = len > 0 ? std::max(0.0, n.dot(light) / len) : 0.0;
          double intensity = ambient + (1 - ambient) * lambert;
          Rgb base = opt.surface;
          if (field) {
            double v = m0 * (*field)[i0] + m1 * (*field)[i1] + m2 * (*field)[i2];
            base = colormap(opt.colormap, hi > lo ? (v - lo) / (hi - lo) : 0.5);
          }
          acc[0] += base.r * intensity, acc[1] += base.g * intensity, acc[2] += base.b * intensity;
        }
      const double inv = 1.0 / (ss * ss);
      auto to8 = [&](double v) { return (unsigned char)std::min(255L, std::max(0L, std::lround(v * inv))); };
      img.set(L.view.x0 + x, L.view.y0 + y, {to8(acc[0]), to8(acc[1]), to8(acc[2])});
    }
  }
  if (field && L.bar.width() > 0) draw_colorbar(img, L.bar, opt.colormap, lo, hi, opt.units, L.text_scale);
  return img;
}

}  // namespace

Image render_mesh(const Vertices& V, const Faces& F, const RenderOptions& opt) {
  return render_impl(V, F, nullptr, opt);
}

Image render_mesh(const Vertices& V, const Faces& F, const Eigen::VectorXd& field, const RenderOptions& opt) {
  return render_impl(V, F, &field, opt);
}

}  // namespace mg::mesh
