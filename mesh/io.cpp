#include "mesh/io.hpp"

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/PolyMesh_ArrayKernelT.hh>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <vector>

#include "autograd/base/atomic_file.hpp"
#include "autograd/base/error.hpp"
#include "autograd/base/read_file.hpp"
#include "mesh/ply_header.hpp"
#include "mesh/validate.hpp"

namespace mg::mesh {

namespace {

struct Traits : OpenMesh::DefaultTraits {
  typedef OpenMesh::Vec3d Point;
  typedef OpenMesh::Vec3d Normal;
  typedef OpenMesh::Vec3uc Color;
};
using OmMesh = OpenMesh::PolyMesh_ArrayKernelT<Traits>;

std::string extension(const std::string& path) {
  auto dot = path.find_last_of('.');
  auto slash = path.find_last_of('/');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  std::string e = path.substr(dot + 1);
  for (char& c : e) c = char(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

// The file as our scan saw it: positions in double, polygons with the line each came from.
struct Scan {
  std::vector<double> xyz;
  std::vector<std::vector<int>> polys;  // 0-based, may be out of range (validation reports it)
  std::vector<int> poly_line;
};

bool parse_doubles(const char*& p, const char* end, double* out, int n) {
  for (int k = 0; k < n; ++k) {
    while (p < end && (*p == ' ' || *p == '\t')) ++p;
    char* q = nullptr;
    out[k] = std::strtod(p, &q);
    if (q == p || q > end) return false;
    p = q;
  }
  return true;
}

// One line at a time; the last line of a truncated file fails to parse and is reported with its number.
template <typename Fn>
void for_each_line(const std::string& text, Fn fn) {
  size_t pos = 0;
  int line = 0;
  while (pos < text.size()) {
    size_t e = text.find('\n', pos);
    if (e == std::string::npos) e = text.size();
    size_t ee = e;
    if (ee > pos && text[ee - 1] == '\r') --ee;
    fn(++line, text.data() + pos, text.data() + ee);
    pos = e + 1;
  }
}

Scan scan_obj(const std::string& path, const std::string& text) {
  Scan s;
  for_each_line(text, [&](int line, const char* p, const char* end) {
    while (p < end && (*p == ' ' || *p == '\t')) ++p;
    if (end - p >= 2 && p[0] == 'v' && (p[1] == ' ' || p[1] == '\t')) {
      ++p;
      double x[3];
      if (!parse_doubles(p, end, x, 3))
        throw Error(msg(path, ": line ", line, ": vertex ", s.xyz.size() / 3, " needs 3 coordinates"));
      s.xyz.insert(s.xyz.end(), x, x + 3);
    } else if (end - p >= 2 && p[0] == 'f' && (p[1] == ' ' || p[1] == '\t')) {
      ++p;
      std::vector<int> poly;
      const long nv = long(s.xyz.size() / 3);
      while (true) {
        while (p < end && (*p == ' ' || *p == '\t')) ++p;
        if (p >= end) break;
        char* q = nullptr;
        long i = std::strtol(p, &q, 10);
        if (q == p || i == 0)
          throw Error(msg(path, ": line ", line, ": face ", s.polys.size(), ": cannot parse vertex index '",
                          printable(std::string(p, std::find_if(p, end, [](char c) { return c == ' ' || c == '\t'; }))),
                          "'"));
        poly.push_back(int(i > 0 ? i - 1 : nv + i));  // negative: relative to the vertices so far
        p = q;
        while (p < end && *p != ' ' && *p != '\t') ++p;  // skip /vt/vn
      }
      if (poly.size() < 3)
        throw Error(msg(path, ": line ", line, ": face ", s.polys.size(), " has ", poly.size(),
                        " vertices (at least 3 needed; truncated file?)"));
      s.polys.push_back(std::move(poly));
      s.poly_line.push_back(line);
    }
  });
  return s;
}

Scan scan_off(const std::string& path, const std::string& text) {
  Scan s;
  long nv = -1, nf = -1;
  bool header = false;
  for_each_line(text, [&](int line, const char* p, const char* end) {
    const char* hash = std::find(p, end, '#');
    end = hash;
    while (p < end && std::isspace(static_cast<unsigned char>(*p))) ++p;
    if (p >= end) return;
    if (!header) {
      if (end - p < 3 || std::strncmp(p, "OFF", 3) != 0)
        throw Error(msg(path, ": line ", line, ": expected the OFF header"));
      header = true;
      p += 3;
      while (p < end && std::isspace(static_cast<unsigned char>(*p))) ++p;
      if (p >= end) return;
    }
    if (nv < 0) {
      double c[2];
      // Integers in int range: long(6.7e101) or long(nan) is undefined (fuzz_mesh crash-5fc901c7).
      auto count = [](double v) { return v >= 0 && v <= 2147483647.0 && v == std::floor(v); };
      if (!parse_doubles(p, end, c, 2) || !count(c[0]) || !count(c[1]))
        throw Error(msg(path, ": line ", line,
                        ": expected 'vertex_count face_count edge_count' (integers in [0, 2147483647])"));
      nv = long(c[0]);
      nf = long(c[1]);
      return;
    }
    if (long(s.xyz.size() / 3) < nv) {
      double x[3];
      if (!parse_doubles(p, end, x, 3))
        throw Error(msg(path, ": line ", line, ": vertex ", s.xyz.size() / 3, " needs 3 coordinates"));
      s.xyz.insert(s.xyz.end(), x, x + 3);
      return;
    }
    if (long(s.polys.size()) >= nf) return;
    char* q = nullptr;
    long n = std::strtol(p, &q, 10);
    std::vector<int> poly;
    for (p = q; long(poly.size()) < n;) {
      long i = std::strtol(p, &q, 10);
      if (q == p) break;
      poly.push_back(int(i));
      p = q;
    }
    if (n < 3 || long(poly.size()) != n)
      throw Error(msg(path, ": line ", line, ": face ", s.polys.size(), " declares ", n, " vertices, has ", poly.size(),
                      " (at least 3 needed; truncated file?)"));
    s.polys.push_back(std::move(poly));
    s.poly_line.push_back(line);
  });
  if (nv < 0) throw Error(msg(path, ": no OFF header and counts"));
  if (long(s.xyz.size() / 3) != nv || long(s.polys.size()) != nf)
    throw Error(msg(path, ": truncated: header declares ", nv, " vertices and ", nf, " faces, file has ",
                    s.xyz.size() / 3, " and ", s.polys.size()));
  return s;
}

// Fan triangulation (a, b, c, d) -> (a, b, c), (a, c, d); tri_poly[t] = polygon of triangle t.
Faces fan(const std::vector<std::vector<int>>& polys, std::vector<int>* tri_poly) {
  size_t n = 0;
  for (auto& p : polys) n += p.size() - 2;
  Faces F(Eigen::Index(n), 3);
  Eigen::Index t = 0;
  for (size_t k = 0; k < polys.size(); ++k)
    for (size_t i = 1; i + 1 < polys[k].size(); ++i, ++t) {
      F.row(t) << polys[k][0], polys[k][i], polys[k][i + 1];
      if (tri_poly) tri_poly->push_back(int(k));
    }
  return F;
}

// OpenMesh's own reading; quiet, because we report problems ourselves.
OmMesh om_read(const std::string& path, bool colors, bool* has_colors) {
  OmMesh om;
  OpenMesh::IO::Options o;
  if (colors) {
    om.request_vertex_colors();
    o += OpenMesh::IO::Options::VertexColor;
  }
  omerr().disable();
  omlog().disable();
  bool ok = OpenMesh::IO::read_mesh(om, path, o);
  omerr().enable();
  omlog().enable();
  if (!ok) throw Error(msg(path, ": OpenMesh cannot parse the file"));
  if (has_colors) *has_colors = colors && o.check(OpenMesh::IO::Options::VertexColor);
  return om;
}

std::vector<std::vector<int>> om_polys(const OmMesh& om) {
  std::vector<std::vector<int>> polys;
  polys.reserve(om.n_faces());
  for (auto f : om.faces()) {
    std::vector<int> p;
    for (auto v : om.fv_range(f)) p.push_back(v.idx());
    polys.push_back(std::move(p));
  }
  return polys;
}

Mesh read_text_mesh(const std::string& path, const std::string& ext, const ReadOptions& opt) {
  std::string text = read_file(path);
  Scan s = ext == "obj" ? scan_obj(path, text) : scan_off(path, text);
  Mesh m;
  m.V = Eigen::Map<const Vertices>(s.xyz.data(), Eigen::Index(s.xyz.size() / 3), 3);
  std::vector<int> tri_poly;
  m.F = fan(s.polys, &tri_poly);
  if (!opt.validate) return m;
  if (auto d = find_mesh_defect(m.V, m.F)) {
    std::string where = d->kind == MeshDefect::NonFinite || d->element < 0
                            ? ""
                            : msg(" (line ", s.poly_line[size_t(tri_poly[size_t(d->element)])], ")");
    throw Error(msg(path, ": ", d->message, where));
  }
  // The validated mesh must read the same through OpenMesh (same vertices, same polygons).
  OmMesh om = om_read(path, false, nullptr);
  if (long(om.n_vertices()) != long(m.V.rows()) || om_polys(om) != s.polys)
    throw Error(msg(path, ": OpenMesh reads ", om.n_vertices(), " vertices and ", om.n_faces(), " faces, our scan ",
                    m.V.rows(), " and ", s.polys.size(), " (unsupported OBJ/OFF feature?)"));
  return m;
}

Mesh read_ply(const std::string& path, const ReadOptions& opt) {
  const PlyCounts counts = check_ply_header(path);
  const long nv = long(counts.vertices), nf = long(counts.faces);
  bool has_colors = false;
  OmMesh om = om_read(path, true, &has_colors);
  auto polys = om_polys(om);
  if (long(om.n_vertices()) > nv)
    for (size_t k = 0; k < polys.size(); ++k)
      for (int v : polys[k])
        if (v >= nv)
          throw Error(
              msg(path, ": face ", k, " is non-manifold or inconsistently oriented (OpenMesh could not add it)"));
  if (long(om.n_vertices()) != nv || long(polys.size()) != nf)
    throw Error(msg(path, ": header declares ", nv, " vertices and ", nf, " faces, OpenMesh read ", om.n_vertices(),
                    " and ", polys.size(), " (faces with a bad index or a repeated vertex are dropped)"));
  Mesh m;
  m.V.resize(Eigen::Index(nv), 3);
  for (auto v : om.vertices())
    for (int k = 0; k < 3; ++k) m.V(v.idx(), k) = om.point(v)[k];
  m.F = fan(polys, nullptr);
  if (has_colors) {
    m.C.resize(Eigen::Index(nv), 3);
    for (auto v : om.vertices())
      for (int k = 0; k < 3; ++k) m.C(v.idx(), k) = om.color(v)[k];
  }
  if (opt.validate) validate_mesh(m.V, m.F, path);
  return m;
}

void check_writable(const std::string& path, const Mesh& m) {
  for (Eigen::Index f = 0; f < m.F.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (m.F(f, k) < 0 || m.F(f, k) >= m.V.rows())
        throw Error(msg(path, ": cannot write: face ", f, " refers to vertex ", m.F(f, k), " of ", m.V.rows()));
  if (m.C.rows() != 0 && m.C.rows() != m.V.rows())
    throw Error(msg(path, ": cannot write: ", m.C.rows(), " colours for ", m.V.rows(), " vertices"));
}

void append_vertex(std::string& out, const char* prefix, const double* p) {
  char b[96];
  int n = std::snprintf(b, sizeof b, "%s%.17g %.17g %.17g\n", prefix, p[0], p[1], p[2]);
  out.append(b, size_t(n));
}

}  // namespace

Mesh read_mesh(const std::string& path, const ReadOptions& opt) {
  std::string ext = extension(path);
  if (ext == "obj" || ext == "off") return read_text_mesh(path, ext, opt);
  if (ext == "ply") return read_ply(path, opt);
  throw Error(msg(path, ": unknown mesh format '.", printable(ext), "' (expected .obj, .ply or .off)"));
}

void write_mesh(const std::string& path, const Mesh& m) {
  std::string ext = extension(path);
  check_writable(path, m);
  std::string out;
  if (ext == "obj" || ext == "off") {
    out.reserve(size_t(m.V.rows() * 60 + m.F.rows() * 24));
    out += ext == "obj" ? msg("# meshgrad: ", m.V.rows(), " vertices, ", m.F.rows(), " faces\n")
                        : msg("OFF\n", m.V.rows(), " ", m.F.rows(), " 0\n");
    for (Eigen::Index v = 0; v < m.V.rows(); ++v) append_vertex(out, ext == "obj" ? "v " : "", m.V.row(v).data());
    int base = ext == "obj" ? 1 : 0;
    for (Eigen::Index f = 0; f < m.F.rows(); ++f)
      out += msg(ext == "obj" ? "f " : "3 ", m.F(f, 0) + base, " ", m.F(f, 1) + base, " ", m.F(f, 2) + base, "\n");
  } else if (ext == "ply") {
    OmMesh om;
    bool colors = m.C.rows() == m.V.rows() && m.V.rows() > 0;
    if (colors) om.request_vertex_colors();
    for (Eigen::Index v = 0; v < m.V.rows(); ++v) {
      auto h = om.add_vertex(OmMesh::Point(m.V(v, 0), m.V(v, 1), m.V(v, 2)));
      if (colors) om.set_color(h, OmMesh::Color(m.C(v, 0), m.C(v, 1), m.C(v, 2)));
    }
    omerr().disable();
    for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
      std::vector<OmMesh::VertexHandle> vh = {OmMesh::VertexHandle(m.F(f, 0)), OmMesh::VertexHandle(m.F(f, 1)),
                                              OmMesh::VertexHandle(m.F(f, 2))};
      if (!om.add_face(vh).is_valid()) {
        omerr().enable();
        throw Error(msg(path, ": cannot write face ", f, " to PLY (non-manifold or inconsistently oriented)"));
      }
    }
    omerr().enable();
    OpenMesh::IO::Options o = OpenMesh::IO::Options::Binary;
    o += OpenMesh::IO::Options::LSB;
    if (colors) o += OpenMesh::IO::Options::VertexColor;
    std::ostringstream s;
    if (!OpenMesh::IO::write_mesh(om, s, ".ply", o)) throw Error(msg(path, ": OpenMesh failed to write PLY"));
    out = s.str();
  } else {
    throw Error(msg(path, ": unknown mesh format '.", printable(ext), "' (expected .obj, .ply or .off)"));
  }
  write_file_atomic(path, out);
}

}  // namespace mg::mesh
