#include "models/data/loader.hpp"

#include <algorithm>

#include <nlohmann/json.hpp>

#include "autograd/base/error.hpp"
#include "autograd/base/json_fields.hpp"
#include "autograd/base/json_file.hpp"
#include "autograd/base/npy.hpp"

namespace mg::data {

namespace {

using json = nlohmann::json;

// Strict access to manifest.json through JsonFields: every failure names the file and the dotted
// key, and is bad data (mg::Error, exit 1), not a usage error.
struct Manifest {
  std::string path;
  json j;
  JsonFields root;

  explicit Manifest(const std::string& dir)
      : path(dir + "/manifest.json"),
        j(read_json_file(path, "the manifest of a folder written by meshgrad prepare")),
        root(j, path, "", Blame::Data) {}

  int64_t count(const std::string& key) {
    JsonFields counts = root.required_section("counts");
    const int64_t n = counts.required<int64_t>(key);
    counts.check(n >= 0, key, "a non-negative integer");
    return n;
  }
  // A manifest names its arrays' files relative to its own folder; an absolute path or a '..' step
  // would make a copied or downloaded PREP read (and trust) a file elsewhere on the machine.
  static std::string inside_file(JsonFields& a) {
    const std::string file = a.required<std::string>("file");
    bool escapes = file.empty() || file[0] == '/';
    for (size_t at = 0; !escapes && at <= file.size();) {
      const size_t slash = std::min(file.find('/', at), file.size());
      escapes = file.compare(at, slash - at, "..") == 0;
      at = slash + 1;
    }
    a.check(!escapes, "file", "a file name inside the prepared folder (not empty, not absolute, no '..')");
    return file;
  }
  // Reads array `name`, checking the manifest's dtype and shape against the expected ones.
  template <typename T>
  std::vector<T> array(const std::string& dir, const std::string& name, const char* dtype,
                       const std::vector<int64_t>& shape) {
    JsonFields a = root.required_section("arrays").required_section(name);
    const std::string file = inside_file(a);
    a.check(a.required<std::string>("dtype") == dtype, "dtype", msg("\"", dtype, "\""));
    a.check(a.required<std::vector<int64_t>>("shape") == shape, "shape", shape_string(shape));
    return read_npy<T>(dir + "/" + file, shape).data;
  }
};

void check_indices(const std::vector<int>& v, int64_t bound, const std::string& what, const std::string& path) {
  for (size_t k = 0; k < v.size(); ++k)
    if (v[k] < 0 || v[k] >= bound)
      throw Error(msg(path, ": ", what, "[", k, "] = ", v[k], " is out of range [0, ", bound, ")"));
}

// PREP/front_face.npy when the manifest lists it: 1-D <i4, ascending, in [0, V), at least 3.
std::vector<int> front_face_mask(Manifest& m, const std::string& dir, int64_t V) {
  JsonFields arrays = m.root.required_section("arrays");
  if (!arrays.has("front_face")) return {};
  JsonFields entry = arrays.section("front_face");
  const auto shape = entry.required<std::vector<int64_t>>("shape");
  entry.check(shape.size() == 1, "shape", "one dimension");
  std::vector<int> v = m.array<int32_t>(dir, "front_face", "<i4", shape);
  const std::string file = dir + "/" + Manifest::inside_file(entry);
  if (v.size() < 3) throw Error(msg(file, ": ", v.size(), " front-face vertices, at least 3 are needed"));
  check_indices(v, V, "front_face.npy", m.path);
  for (size_t k = 1; k < v.size(); ++k)
    if (v[k] <= v[k - 1])
      throw Error(msg(file, ": not strictly ascending at entry ", k, " (", v[k - 1], " then ", v[k], ")"));
  return v;
}

}  // namespace

void Normalisation::normalise(const float* x, float* out, int64_t rows) const {
  const size_t n = min.size();
  for (int64_t r = 0; r < rows; ++r)
    for (size_t d = 0; d < n; ++d)
      out[size_t(r) * n + d] = float((double(x[size_t(r) * n + d]) - centre(d)) / half_range(d) * 0.9);
}

void Normalisation::denormalise(const float* x, float* out, int64_t rows) const {
  const size_t n = min.size();
  for (int64_t r = 0; r < rows; ++r)
    for (size_t d = 0; d < n; ++d)
      out[size_t(r) * n + d] = float(double(x[size_t(r) * n + d]) / 0.9 * half_range(d) + centre(d));
}

std::vector<float> Normalisation::scale() const {
  std::vector<float> s(min.size());
  for (size_t d = 0; d < s.size(); ++d) s[d] = float(half_range(d) / 0.9);
  return s;
}

std::vector<float> Normalisation::centre() const {
  std::vector<float> c(min.size());
  for (size_t d = 0; d < c.size(); ++d) c[d] = float(centre(d));
  return c;
}

PreparedData PreparedData::open(const std::string& dir) {
  Manifest m(dir);
  m.root.check(m.root.required<std::string>("format") == "meshgrad-prep", "format", "\"meshgrad-prep\"");
  m.root.check(m.root.required<int>("version") == 1, "version", "1 (the version this build reads)");

  PreparedData p;
  p.dir_ = dir;
  p.layout_ = m.root.required<std::string>("layout");
  p.grid_ = m.root.required<bool>("grid");
  const int64_t N = m.count("identities"), E = m.count("expressions"), M = m.count("meshes"), V = m.count("vertices"),
                F = m.count("faces"), T = m.count("expression_targets"), A = m.count("augmented");
  p.n_vertices_ = int(V);
  p.n_meshes_ = int(M);
  p.n_aug_ = int(A);
  p.n_targets_ = int(T);
  p.row_ = size_t(V) * 9;
  p.identity_names_ = m.root.required<std::vector<std::string>>("identities");
  p.expression_names_ = m.root.required<std::vector<std::string>>("expressions");
  if (int64_t(p.identity_names_.size()) != N || int64_t(p.expression_names_.size()) != E)
    throw Error(msg(m.path, ": keys 'identities'/'expressions' do not match counts.identities/counts.expressions"));
  JsonFields split = m.root.required_section("split");
  p.train_ids_ = split.required<std::vector<int>>("train");
  p.test_ids_ = split.required<std::vector<int>>("test");
  check_indices(p.train_ids_, N, "split.train", m.path);
  check_indices(p.test_ids_, N, "split.test", m.path);
  if (split.has("test_expressions")) {
    for (const std::string& e : split.required<std::vector<std::string>>("test_expressions")) {
      auto it = std::find(p.expression_names_.begin(), p.expression_names_.end(), e);
      if (it == p.expression_names_.end())
        throw Error(msg(m.path, ": split.test_expressions names '", e, "', which is not in 'expressions'"));
      p.test_expressions_.push_back(int(it - p.expression_names_.begin()));
    }
    std::sort(p.test_expressions_.begin(), p.test_expressions_.end());
  }

  auto faces = m.array<int32_t>(dir, "faces", "<i4", {F, 3});
  p.faces_ = Eigen::Map<mesh::Faces>(faces.data(), F, 3);
  auto ref = m.array<double>(dir, "reference", "<f8", {V, 3});
  p.reference_ = Eigen::Map<mesh::Vertices>(ref.data(), V, 3);
  p.meshes_ = m.array<double>(dir, "meshes", "<f8", {M, V, 3});
  p.mesh_identity_ = m.array<int32_t>(dir, "mesh_identity", "<i4", {M});
  p.mesh_expression_ = m.array<int32_t>(dir, "mesh_expression", "<i4", {M});
  p.mesh_exp_target_ = m.array<int32_t>(dir, "mesh_exp_target", "<i4", {M});
  p.identity_mesh_ = m.array<int32_t>(dir, "identity_mesh", "<i4", {N});
  check_indices(p.mesh_identity_, N, "mesh_identity.npy", m.path);
  check_indices(p.mesh_expression_, E, "mesh_expression.npy", m.path);
  check_indices(p.mesh_exp_target_, T, "mesh_exp_target.npy", m.path);
  check_indices(p.identity_mesh_, M, "identity_mesh.npy", m.path);
  p.dr_ = m.array<float>(dir, "dr", "<f4", {M, V, 9});
  p.dr_exp_ = m.array<float>(dir, "dr_exp", "<f4", {T, V, 9});
  p.meshes_exp_ = m.array<double>(dir, "meshes_exp", "<f8", {T, V, 3});
  p.dr_mean_ = m.array<float>(dir, "dr_mean", "<f4", {V, 9});
  p.dr_aug_ = m.array<float>(dir, "dr_aug", "<f4", {A, V, 9});
  p.norm_.min = m.array<double>(dir, "norm_min", "<f8", {V * 9});
  p.norm_.max = m.array<double>(dir, "norm_max", "<f8", {V * 9});
  for (size_t d = 0; d < p.row_; ++d)
    if (!(p.norm_.min[d] <= p.norm_.max[d]))
      throw Error(msg(dir, "/norm_min.npy: dimension ", d, " has min ", p.norm_.min[d], " > max ", p.norm_.max[d]));

  p.front_face_ = front_face_mask(m, dir, V);

  for (int k = 0; k < int(M); ++k) (p.is_test_mesh(k) ? p.test_meshes_ : p.train_meshes_).push_back(k);
  return p;
}

bool PreparedData::is_test_identity(int identity) const {
  return std::binary_search(test_ids_.begin(), test_ids_.end(), identity);
}

bool PreparedData::is_test_mesh(int k) const {
  if (!test_expressions_.empty())
    return std::binary_search(test_expressions_.begin(), test_expressions_.end(), mesh_expression_[size_t(k)]);
  return is_test_identity(mesh_identity_[size_t(k)]);
}

mesh::Vertices PreparedData::mesh(int k) const {
  return Eigen::Map<const mesh::Vertices>(meshes_.data() + size_t(k) * n_vertices_ * 3, n_vertices_, 3);
}

mesh::Vertices PreparedData::exp_mesh(int target) const {
  return Eigen::Map<const mesh::Vertices>(meshes_exp_.data() + size_t(target) * n_vertices_ * 3, n_vertices_, 3);
}

mesh::Features PreparedData::to_features(const float* g, int vertices) {
  return Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, 9, Eigen::RowMajor>>(g, vertices, 9).cast<double>();
}

}  // namespace mg::data
