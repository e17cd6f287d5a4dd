#include "models/data/loader.hpp"

#include <algorithm>
#include <fstream>

#include <nlohmann/json.hpp>

#include "autograd/base/error.hpp"
#include "autograd/base/npy.hpp"
#include "models/data/data_rng.hpp"

namespace mg::data {

namespace {

using json = nlohmann::json;

// Strict access to manifest.json: every failure names the file and the key.
struct Manifest {
  json j;
  std::string path;

  const json& at(const json& obj, const std::string& key, const std::string& where) const {
    if (!obj.is_object() || !obj.contains(key)) throw Error(msg(path, ": missing key '", where, key, "'"));
    return obj.at(key);
  }
  int64_t count(const std::string& key) const {
    const json& v = at(at(j, "counts", ""), key, "counts.");
    if (!v.is_number_integer() || v.get<int64_t>() < 0)
      throw Error(msg(path, ": key 'counts.", key, "' must be a non-negative integer, got ", v.dump()));
    return v.get<int64_t>();
  }
  template <typename T>
  std::vector<T> list(const json& obj, const std::string& key, const std::string& where) const {
    const json& v = at(obj, key, where);
    try {
      return v.get<std::vector<T>>();
    } catch (const std::exception&) {
      throw Error(msg(path, ": key '", where, key, "' must be a list, got ", printable(v.dump(), 80)));
    }
  }
  // A manifest names its arrays' files relative to its own folder; an absolute path or a '..' step
  // would make a copied or downloaded PREP read (and trust) a file elsewhere on the machine.
  std::string inside_file(const json& v, const std::string& key) const {
    if (!v.is_string() || v.get<std::string>().empty())
      throw Error(msg(path, ": key '", key, "' must be a non-empty file name, got ", printable(v.dump(), 80)));
    const std::string file = v.get<std::string>();
    bool escapes = file[0] == '/';
    for (size_t at = 0; !escapes && at <= file.size();) {
      const size_t slash = std::min(file.find('/', at), file.size());
      escapes = file.compare(at, slash - at, "..") == 0;
      at = slash + 1;
    }
    if (escapes)
      throw Error(msg(path, ": key '", key, "' is ", printable(v.dump(), 80),
                      ", a path outside the prepared folder (expected a file name inside it)"));
    return file;
  }
  // Reads array `name`, checking the manifest's dtype and shape against the expected ones.
  template <typename T>
  std::vector<T> array(const std::string& dir, const std::string& name, const char* dtype,
                       const std::vector<int64_t>& shape) const {
    const json& a = at(at(j, "arrays", ""), name, "arrays.");
    const std::string where = "arrays." + name + ".";
    const std::string file = inside_file(at(a, "file", where), where + "file");
    if (at(a, "dtype", where) != dtype)
      throw Error(msg(path, ": key '", where, "dtype' is ", at(a, "dtype", where).dump(), ", expected \"", dtype, "\""));
    if (list<int64_t>(a, "shape", where) != shape)
      throw Error(msg(path, ": key '", where, "shape' is ", at(a, "shape", where).dump(), ", expected ", shape_string(shape)));
    return read_npy<T>(dir + "/" + file, shape).data;
  }
};

void check_indices(const std::vector<int>& v, int64_t bound, const std::string& what, const std::string& path) {
  for (size_t k = 0; k < v.size(); ++k)
    if (v[k] < 0 || v[k] >= bound)
      throw Error(msg(path, ": ", what, "[", k, "] = ", v[k], " is out of range [0, ", bound, ")"));
}

// PREP/front_face.npy when the manifest lists it: 1-D <i4, ascending, in [0, V), at least 3.
std::vector<int> front_face_mask(const Manifest& m, const std::string& dir, int64_t V) {
  const json& arrays = m.at(m.j, "arrays", "");
  if (!arrays.contains("front_face")) return {};
  const auto shape = m.list<int64_t>(m.at(arrays, "front_face", "arrays."), "shape", "arrays.front_face.");
  if (shape.size() != 1) throw Error(msg(m.path, ": key 'arrays.front_face.shape' must be one-dimensional"));
  std::vector<int> v = m.array<int32_t>(dir, "front_face", "<i4", shape);
  const std::string file = dir + "/" + m.at(arrays, "front_face", "arrays.").value("file", "front_face.npy");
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
    for (size_t d = 0; d < n; ++d) {
      double c = 0.5 * (max[d] + min[d]), h = 0.5 * (max[d] - min[d]);
      if (h < 0.5e-12) h = 1.0;
      out[size_t(r) * n + d] = float((double(x[size_t(r) * n + d]) - c) / h * 0.9);
    }
}

void Normalisation::denormalise(const float* x, float* out, int64_t rows) const {
  const size_t n = min.size();
  for (int64_t r = 0; r < rows; ++r)
    for (size_t d = 0; d < n; ++d) {
      double c = 0.5 * (max[d] + min[d]), h = 0.5 * (max[d] - min[d]);
      if (h < 0.5e-12) h = 1.0;
      out[size_t(r) * n + d] = float(double(x[size_t(r) * n + d]) / 0.9 * h + c);
    }
}

std::vector<float> Normalisation::scale() const {
  std::vector<float> s(min.size());
  for (size_t d = 0; d < s.size(); ++d) {
    double h = 0.5 * (max[d] - min[d]);
    s[d] = float((h < 0.5e-12 ? 1.0 : h) / 0.9);
  }
  return s;
}

PreparedData PreparedData::open(const std::string& dir) {
  Manifest m;
  m.path = dir + "/manifest.json";
  std::ifstream in(m.path);
  if (!in) throw Error(msg(m.path, ": cannot open (not a folder written by meshgrad prepare?)"));
  try {
    m.j = json::parse(in);
  } catch (const std::exception& e) {
    throw Error(msg(m.path, ": not valid JSON (", printable(e.what(), 400), ")"));
  }
  if (m.at(m.j, "format", "") != "meshgrad-prep") throw Error(msg(m.path, ": key 'format' is not \"meshgrad-prep\""));
  if (m.at(m.j, "version", "") != 1) throw Error(msg(m.path, ": key 'version' is ", m.j["version"].dump(), ", this build reads 1"));

  PreparedData p;
  p.dir_ = dir;
  p.layout_ = m.at(m.j, "layout", "").get<std::string>();
  p.grid_ = m.at(m.j, "grid", "").get<bool>();
  const int64_t N = m.count("identities"), E = m.count("expressions"), M = m.count("meshes"), V = m.count("vertices"),
                F = m.count("faces"), T = m.count("expression_targets"), A = m.count("augmented");
  p.n_vertices_ = int(V);
  p.n_meshes_ = int(M);
  p.n_aug_ = int(A);
  p.n_targets_ = int(T);
  p.row_ = size_t(V) * 9;
  p.identity_names_ = m.list<std::string>(m.j, "identities", "");
  p.expression_names_ = m.list<std::string>(m.j, "expressions", "");
  if (int64_t(p.identity_names_.size()) != N || int64_t(p.expression_names_.size()) != E)
    throw Error(msg(m.path, ": keys 'identities'/'expressions' do not match counts.identities/counts.expressions"));
  const json& split = m.at(m.j, "split", "");
  p.train_ids_ = m.list<int>(split, "train", "split.");
  p.test_ids_ = m.list<int>(split, "test", "split.");
  check_indices(p.train_ids_, N, "split.train", m.path);
  check_indices(p.test_ids_, N, "split.test", m.path);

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

  for (int k = 0; k < int(M); ++k) (p.is_test_identity(p.mesh_identity_[size_t(k)]) ? p.test_meshes_ : p.train_meshes_).push_back(k);
  return p;
}

bool PreparedData::is_test_identity(int identity) const {
  return std::binary_search(test_ids_.begin(), test_ids_.end(), identity);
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

BatchIterator::BatchIterator(const PreparedData& data, BatchSource source, int batch_size, uint64_t seed, bool shuffle)
    : d_(data), source_(source), batch_size_(batch_size), seed_(seed), shuffle_(shuffle) {
  if (batch_size < 1) throw UsageError(msg("batch size must be >= 1, got ", batch_size));
  if (source == BatchSource::Train) items_ = data.train_meshes();
  else if (source == BatchSource::Test) items_ = data.test_meshes();
  else
    for (int n = 0; n < data.augmented(); ++n) items_.push_back(n);
  start_epoch(0);
}

void BatchIterator::start_epoch(int epoch) {
  order_ = items_;
  if (shuffle_) DataRng::stream(seed_, Stream::Shuffle, uint64_t(epoch) * 4 + uint64_t(source_)).shuffle(order_);
  pos_ = 0;
}

bool BatchIterator::next(Batch& b) {
  if (pos_ >= order_.size()) return false;
  const size_t row = d_.row_;
  b.size = int(std::min(order_.size() - pos_, size_t(batch_size_)));
  b.index.assign(order_.begin() + long(pos_), order_.begin() + long(pos_) + b.size);
  pos_ += size_t(b.size);
  for (auto* v : {&b.G, &b.G_id, &b.G_exp}) v->resize(size_t(b.size) * row);
  const auto& norm = d_.normalisation();
  for (int s = 0; s < b.size; ++s) {
    const int k = b.index[size_t(s)];
    const bool aug = source_ == BatchSource::Augmented;
    norm.normalise(aug ? d_.G_aug(k) : d_.G(k), b.G.data() + size_t(s) * row, 1);
    norm.normalise(aug ? d_.G_aug(k) : d_.G_id(k), b.G_id.data() + size_t(s) * row, 1);
    norm.normalise(aug ? d_.G_mean() : d_.G_exp(k), b.G_exp.data() + size_t(s) * row, 1);
  }
  return true;
}

}  // namespace mg::data
