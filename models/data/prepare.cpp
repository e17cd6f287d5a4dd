#include "models/data/prepare.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "autograd/base/error.hpp"
#include "autograd/base/progress.hpp"
#include "mesh/dr_decode.hpp"
#include "mesh/dr_encode.hpp"
#include "models/data/augment.hpp"
#include "models/data/dataset_coma.hpp"
#include "models/data/dataset_fwh.hpp"
#include "models/data/parallel_items.hpp"
#include "models/data/prepare_arrays.hpp"
#include "models/data/staging_dir.hpp"

namespace mg::data {

namespace {

constexpr int D = mesh::kDrDims;

// Slot `slot` of a float32 array of meshes, #V by 9 each.
using StoredDr = Eigen::Matrix<float, Eigen::Dynamic, D, Eigen::RowMajor>;

void store(std::vector<float>& dst, size_t slot, const mesh::Features& g) {
  Eigen::Map<StoredDr>(dst.data() + slot * size_t(g.rows()) * D, g.rows(), D) = g.cast<float>();
}

mesh::Features load(const std::vector<float>& src, size_t slot, int V) {
  return Eigen::Map<const StoredDr>(src.data() + slot * size_t(V) * D, V, D).cast<double>();
}

// Per-dimension min/max over the listed rows of the listed arrays (the values as stored, float32,
// so that normalising a stored feature uses exactly the numbers the statistics saw).
void extend_min_max(const std::vector<float>& a, const std::vector<int>& rows, size_t row, std::vector<double>& lo,
                    std::vector<double>& hi) {
  for (int r : rows)
    for (size_t x = 0; x < row; ++x) {
      double v = a[size_t(r) * row + x];
      lo[x] = std::min(lo[x], v);
      hi[x] = std::max(hi[x], v);
    }
}

std::vector<int> iota(int n) {
  std::vector<int> v(size_t(std::max(n, 0)));
  for (int i = 0; i < n; ++i) v[size_t(i)] = i;
  return v;
}

// DATA/front_face.txt (optional): 0-based vertex indices of the dataset's topology, one per line,
// any order (the authors' front_part_v.txt is not sorted; CRLF is fine). Sorted and deduplicated,
// then mapped through the decimation's kept-vertex list (indices of removed vertices are dropped).
// Returns {} when the file is absent; throws mg::Error naming the file otherwise.
std::vector<int32_t> read_front_face(const std::string& data_dir, const FaceDataset& d, int& listed) {
  const std::string path = data_dir + "/front_face.txt";
  if (!std::filesystem::exists(path)) return {};
  std::ifstream in(path);
  if (!in) throw Error(msg(path, ": cannot be read"));
  std::vector<int32_t> idx;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    std::istringstream ls(line);
    long long v;
    std::string rest;
    if (!(ls >> v)) {
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;  // blank line
      throw Error(msg(path, ": line ", n, " is not a vertex index: '", printable(line, 80), "'"));
    }
    if (ls >> rest) throw Error(msg(path, ": line ", n, " holds more than one value: '", printable(line, 80), "'"));
    if (v < 0 || v >= d.original_vertices)
      throw Error(msg(path, ": line ", n, ": vertex ", v, " is out of range [0, ", d.original_vertices, ")"));
    idx.push_back(int32_t(v));
  }
  std::sort(idx.begin(), idx.end());
  idx.erase(std::unique(idx.begin(), idx.end()), idx.end());
  listed = int(idx.size());
  if (!d.kept_vertices.empty()) {
    std::vector<int32_t> to_new(size_t(d.original_vertices), -1);
    for (size_t n = 0; n < d.kept_vertices.size(); ++n) to_new[size_t(d.kept_vertices[n])] = int32_t(n);
    std::vector<int32_t> mapped;
    for (int32_t v : idx)
      if (to_new[size_t(v)] >= 0) mapped.push_back(to_new[size_t(v)]);
    std::sort(mapped.begin(), mapped.end());
    idx = std::move(mapped);
  }
  if (idx.size() < 3)
    throw Error(msg(path, ": ", idx.size(), " front-face vertices",
                    d.kept_vertices.empty() ? "" : " survive the decimation",
                    ", at least 3 are needed for a rigid fit"));
  return idx;
}

}  // namespace

std::vector<int> test_split(int n, int k) {
  if (k < 0) k = std::max(2, n / 10);  // docs/data.md: the last 10 % of identities, at least 2
  if (k < 1 || n - k < 2)
    throw UsageError(msg("prepare: ", n, " identities cannot give ", k,
                         " test identities and at least 2 training identities (set --test-identities)"));
  std::vector<int> test;
  for (int i = n - k; i < n; ++i) test.push_back(i);
  return test;
}

namespace {

void check_options(const PrepareOptions& o) {
  if (o.data.empty() || o.out.empty()) throw UsageError("prepare: --data and --out are required");
  if (o.layout != "fwh" && o.layout != "coma")
    throw UsageError(msg("prepare: --layout must be fwh or coma, got '", printable(o.layout), "'"));
  if (o.augment < 0) throw UsageError(msg("prepare: --augment must be >= 0, got ", o.augment));
  if (o.augment_m < 1) throw UsageError(msg("prepare: --augment-m must be >= 1, got ", o.augment_m));
  if (o.vertices < 0 || (o.vertices > 0 && o.vertices < 100))
    throw UsageError(msg("prepare: --vertices must be 0 (full) or >= 100, got ", o.vertices));
  if (o.threads < 0) throw UsageError(msg("prepare: --threads must be >= 0, got ", o.threads));
  if (!o.test_expressions.empty() && o.layout != "coma")
    throw UsageError("prepare: --test-expressions needs --layout coma (an fwh expression target is a mean over "
                     "identities, which would carry the held-out meshes into training)");
  if (!o.test_expressions.empty() && o.test_identities >= 0)
    throw UsageError("prepare: --test-expressions and --test-identities are two different splits; give one");
}

// The steps of docs/data.md, "meshgrad prepare", each filling its arrays of `a`.

// Step 2: the last identities are the test split, the others train; or, with --test-expressions,
// every identity trains and tests, and the held-out sequences are the test meshes.
void split(PrepArrays& a, const PrepareOptions& o) {
  const int N = int(a.data.identities.size());
  if (o.test_expressions.empty()) {
    a.test_ids = test_split(N, o.test_identities);
    for (int i = 0; i < N - int(a.test_ids.size()); ++i) a.train_ids.push_back(i);
    return;
  }
  if (N < 2) throw UsageError(msg("prepare: ", o.data, " has ", N, " identity; the statistics need at least 2"));
  for (int i = 0; i < N; ++i) a.train_ids.push_back(i);
  a.test_ids = a.train_ids;
  const auto& labels = a.data.expressions;
  for (const std::string& e : o.test_expressions)
    a.test_expressions.push_back(int(std::find(labels.begin(), labels.end(), e) - labels.begin()));  // read_coma checked them
  std::sort(a.test_expressions.begin(), a.test_expressions.end());
  a.test_expressions.erase(std::unique(a.test_expressions.begin(), a.test_expressions.end()), a.test_expressions.end());
}

// Step 3: the DR reference is the mean neutral of the training identities.
void mean_neutral(PrepArrays& a) {
  const FaceDataset& d = a.data;
  a.reference = mesh::Vertices::Zero(d.V[0].rows(), 3);
  for (int i : a.train_ids) a.reference += d.V[size_t(d.identity_mesh[size_t(i)])];
  a.reference /= double(a.train_ids.size());
}

// Steps 4-5: Ḡ = DR of the mean neutral (paper eq. 5; zero up to rounding, since it is the
// reference), and G of every mesh (so also G_id = G of M(i, 0)).
void encode_meshes(PrepArrays& a, const mesh::DrReference& ref, int threads, Progress& progress) {
  const FaceDataset& d = a.data;
  const size_t row = size_t(ref.n_vertices()) * D;
  a.dr_mean.resize(row);
  store(a.dr_mean, 0, mesh::dr_encode(ref, a.reference));
  const int M = int(d.items.size());
  a.dr.resize(size_t(M) * row);
  for_each_item(M, threads, progress, "encode",
                [&](int k) { store(a.dr, size_t(k), mesh::dr_encode(ref, d.V[size_t(k)])); });
}

// Step 6, fwh (paper §4.1): M_exp(j) = mean over TRAINING identities of M(·, j); G_exp = DR of it.
void grid_expression_targets(PrepArrays& a, const mesh::DrReference& ref, int threads, Progress& progress) {
  const FaceDataset& d = a.data;
  const int M = int(d.items.size()), V = ref.n_vertices(), E = int(d.expressions.size());
  a.mesh_exp_target.resize(size_t(M));
  a.dr_exp.resize(size_t(E) * size_t(V) * D);
  a.meshes_exp.resize(size_t(E) * V * 3);
  a.exp_target_identity.assign(size_t(E), -1);
  for_each_item(E, threads, progress, "expression", [&](int j) {
    mesh::Vertices m = mesh::Vertices::Zero(V, 3);
    for (int i : a.train_ids) m += d.V[size_t(i * E + j)];
    m /= double(a.train_ids.size());
    std::copy(m.data(), m.data() + size_t(V) * 3, a.meshes_exp.begin() + size_t(j) * V * 3);
    store(a.dr_exp, size_t(j), mesh::dr_encode(ref, m));
  });
  for (int k = 0; k < M; ++k) a.mesh_exp_target[size_t(k)] = d.items[size_t(k)].expression;
}

// Step 6, coma (paper §4.4): no expression grid. The target of mesh k is its residual DR against
// its identity mesh, placed on the mean face: G_exp = Ḡ + (G − G_id); M_exp = decode(G_exp).
void residual_expression_targets(PrepArrays& a, const mesh::DrDecoder& decoder, int threads, Progress& progress) {
  const FaceDataset& d = a.data;
  const int M = int(d.items.size()), V = decoder.n_vertices();
  const size_t row = size_t(V) * D;
  a.mesh_exp_target.resize(size_t(M));
  a.dr_exp.resize(size_t(M) * row);
  a.meshes_exp.resize(size_t(M) * V * 3);
  a.exp_target_identity.resize(size_t(M));
  for_each_item(M, threads, progress, "residual", [&](int k) {
    const size_t id_mesh = size_t(d.identity_mesh[size_t(d.items[size_t(k)].identity)]);
    for (size_t x = 0; x < row; ++x)
      a.dr_exp[size_t(k) * row + x] = a.dr_mean[x] + (a.dr[size_t(k) * row + x] - a.dr[id_mesh * row + x]);
    mesh::Vertices m = decoder.decode(load(a.dr_exp, size_t(k), V));
    std::copy(m.data(), m.data() + size_t(V) * 3, a.meshes_exp.begin() + size_t(k) * V * 3);
  });
  for (int k = 0; k < M; ++k) {
    a.mesh_exp_target[size_t(k)] = k;
    a.exp_target_identity[size_t(k)] = d.items[size_t(k)].identity;
  }
}

// Step 7 (paper §3.4): augmented identities from the training identities' neutral DR only.
void augment(PrepArrays& a, const PrepareOptions& o, const mesh::DrReference& ref, const mesh::DrDecoder& decoder,
             Progress& progress) {
  const FaceDataset& d = a.data;
  const int V = ref.n_vertices();
  a.aug_m = std::min(o.augment_m, int(a.train_ids.size()));
  std::vector<mesh::Features> neutral_dr(d.identities.size());
  for (int i : a.train_ids) neutral_dr[size_t(i)] = load(a.dr, size_t(d.identity_mesh[size_t(i)]), V);
  check_augmentation_memory(o.augment, V, a.aug_m, "prepare: --augment");
  a.dr_aug.resize(size_t(o.augment) * size_t(V) * D);
  a.aug_sources.resize(size_t(o.augment) * a.aug_m);
  a.aug_coefficients.resize(size_t(o.augment) * a.aug_m);
  for_each_item(o.augment, o.threads, progress, "augment", [&](int n) {
    AugmentDraw draw = draw_augmentation(o.seed, uint64_t(n), a.train_ids, a.aug_m, o.augment_signed);
    store(a.dr_aug, size_t(n), augment_identity(draw, neutral_dr, ref, decoder));
    std::copy(draw.sources.begin(), draw.sources.end(), a.aug_sources.begin() + size_t(n) * a.aug_m);
    std::copy(draw.coefficients.begin(), draw.coefficients.end(), a.aug_coefficients.begin() + size_t(n) * a.aug_m);
  });
}

// Step 8: the normalisation statistics from the training split only: G of every training mesh
// (G_id is among them), the expression targets built from training identities, Ḡ, and the
// augmented identities (interpolations of training identities). Test meshes never enter.
void normalisation_statistics(PrepArrays& a, int augmented) {
  const FaceDataset& d = a.data;
  const size_t row = a.dr_mean.size();
  a.norm_min.assign(row, std::numeric_limits<double>::infinity());
  a.norm_max.assign(row, -std::numeric_limits<double>::infinity());
  std::vector<int> train_meshes, train_targets;
  std::vector<bool> is_train_target(a.exp_target_identity.size(), false);
  for (int k = 0; k < int(d.items.size()); ++k)
    if (a.is_train_mesh(k)) {
      train_meshes.push_back(k);
      is_train_target[size_t(a.mesh_exp_target[size_t(k)])] = true;
    }
  // The targets training meshes are supervised with (fwh: every M_exp, built from training
  // identities; coma: each training mesh's own residual).
  for (int t = 0; t < int(is_train_target.size()); ++t)
    if (is_train_target[size_t(t)]) train_targets.push_back(t);
  extend_min_max(a.dr, train_meshes, row, a.norm_min, a.norm_max);
  extend_min_max(a.dr_exp, train_targets, row, a.norm_min, a.norm_max);
  extend_min_max(a.dr_mean, {0}, row, a.norm_min, a.norm_max);
  extend_min_max(a.dr_aug, iota(augmented), row, a.norm_min, a.norm_max);
  a.stats_from = {"dr[train meshes]", "dr_exp[targets of training meshes]", "dr_mean", "dr_aug[all]"};
}

}  // namespace

bool PrepArrays::is_train_mesh(int k) const {
  const auto& item = data.items[size_t(k)];
  return std::binary_search(train_ids.begin(), train_ids.end(), item.identity) &&
         !std::binary_search(test_expressions.begin(), test_expressions.end(), item.expression);
}

PrepareResult prepare(const PrepareOptions& o) {
  check_options(o);
  Progress progress("prepare", o.quiet);
  StagingDir out(o.out, "manifest.json");  // nothing appears under PREP unless every step succeeds

  PrepArrays a;
  DatasetOptions read{o.vertices, o.threads, o.quiet};
  a.data = o.layout == "fwh" ? read_fwh(o.data, read)
                             : read_coma(o.data, {o.coma_neutral, o.coma_frame_step, o.test_expressions}, read);
  a.front_face = read_front_face(o.data, a.data, a.front_face_listed);
  split(a, o);
  mean_neutral(a);
  const mesh::DrReference ref = mesh::make_dr_reference(a.reference, a.data.F);
  const mesh::DrDecoder decoder(ref);
  encode_meshes(a, ref, o.threads, progress);
  if (a.data.grid) grid_expression_targets(a, ref, o.threads, progress);
  else residual_expression_targets(a, decoder, o.threads, progress);
  augment(a, o, ref, decoder, progress);
  normalisation_statistics(a, o.augment);

  write_prep(out.path(), a, o);
  out.commit();
  const int N = int(a.data.identities.size()), M = int(a.data.items.size()), V = ref.n_vertices();
  progress.finish_line(msg(N, " identities (", a.train_ids.size(), " train, ", a.test_ids.size(), " test), ", M,
                           " meshes, ", V, " vertices, ", o.augment, " augmented -> ", o.out));
  return {N, int(a.train_ids.size()), int(a.test_ids.size()), M, V, o.augment, progress.seconds()};
}

}  // namespace mg::data
