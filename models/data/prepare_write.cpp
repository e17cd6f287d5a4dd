// Writing PREP: one .npy per array and manifest.json describing them (docs/data.md).
#include <nlohmann/json.hpp>

#include "autograd/base/atomic_file.hpp"
#include "autograd/base/npy.hpp"
#include "mesh/io.hpp"
#include "models/data/prepare_arrays.hpp"

namespace mg::data {

namespace {

// The manifest's split: identities (the paper's rule or --test-identities), or with
// --test-expressions the held-out expression labels (every identity in both lists).
nlohmann::json split_section(const PrepArrays& a, const PrepareOptions& o) {
  nlohmann::json s = {{"train", a.train_ids}, {"test", a.test_ids}};
  if (!a.test_expressions.empty()) {
    std::vector<std::string> names;
    for (int e : a.test_expressions) names.push_back(a.data.expressions[size_t(e)]);
    s["test_expressions"] = names;
    s["rule"] = "--test-expressions: meshes of these expressions are test, every other mesh trains (docs/data.md, "
                "Expression split)";
  } else {
    s["rule"] = o.test_identities < 0
                    ? "the paper's split (docs/data.md, Split): the last max(2, floor(N/10)) identities are test"
                    : "--test-identities K: the last K identities are test";
  }
  return s;
}


using json = nlohmann::json;

template <typename T>
const char* dtype_of();
template <>
const char* dtype_of<float>() {
  return "<f4";
}
template <>
const char* dtype_of<double>() {
  return "<f8";
}
template <>
const char* dtype_of<int32_t>() {
  return "<i4";
}

class ArrayWriter {
 public:
  ArrayWriter(std::string dir, json& arrays) : dir_(std::move(dir)), arrays_(arrays) {}
  template <typename T>
  void operator()(const std::string& name, const std::vector<int64_t>& shape, const T* data) {
    const std::string file = name + ".npy";
    write_npy(dir_ + "/" + file, shape, data);
    arrays_[name] = {{"file", file}, {"dtype", dtype_of<T>()}, {"shape", shape}};
  }
  template <typename T>
  void operator()(const std::string& name, const std::vector<int64_t>& shape, const std::vector<T>& v) {
    (*this)(name, shape, v.data());
  }

 private:
  std::string dir_;
  json& arrays_;
};

}  // namespace

void write_prep(const std::string& dir, const PrepArrays& a, const PrepareOptions& o) {
  const FaceDataset& d = a.data;
  const int64_t N = int64_t(d.identities.size()), M = int64_t(d.items.size()), V = a.reference.rows(), F = d.F.rows(),
                T = int64_t(a.exp_target_identity.size()), A = int64_t(a.dr_aug.size()) / (V * 9), m = a.aug_m;
  json arrays = json::object();
  ArrayWriter w(dir, arrays);
  std::vector<int32_t> faces(d.F.data(), d.F.data() + F * 3);
  w("faces", {F, 3}, faces);
  w("reference", {V, 3}, a.reference.data());
  std::vector<double> meshes(size_t(M * V * 3));
  for (int64_t k = 0; k < M; ++k)
    std::copy(d.V[size_t(k)].data(), d.V[size_t(k)].data() + V * 3, meshes.begin() + k * V * 3);
  w("meshes", {M, V, 3}, meshes);
  std::vector<int32_t> mesh_identity, mesh_expression;
  for (auto& it : d.items) {
    mesh_identity.push_back(it.identity);
    mesh_expression.push_back(it.expression);
  }
  w("mesh_identity", {M}, mesh_identity);
  w("mesh_expression", {M}, mesh_expression);
  w("mesh_exp_target", {M}, a.mesh_exp_target);
  w("identity_mesh", {N}, d.identity_mesh);
  w("dr", {M, V, 9}, a.dr);
  w("dr_exp", {T, V, 9}, a.dr_exp);
  w("meshes_exp", {T, V, 3}, a.meshes_exp);
  w("exp_target_identity", {T}, a.exp_target_identity);
  w("dr_mean", {V, 9}, a.dr_mean);
  w("dr_aug", {A, V, 9}, a.dr_aug);
  w("aug_sources", {A, m}, a.aug_sources);
  w("aug_coefficients", {A, m}, a.aug_coefficients);
  w("norm_min", {V * 9}, a.norm_min);
  w("norm_max", {V * 9}, a.norm_max);
  if (!a.front_face.empty()) w("front_face", {int64_t(a.front_face.size())}, a.front_face);  // optional
  mesh::write_mesh(dir + "/reference.obj", mesh::Mesh{a.reference, d.F, {}});

  json files = json::array();
  for (auto& it : d.items) files.push_back(it.file);
  json manifest = {
      {"format", "meshgrad-prep"},
      {"version", 1},
      {"layout", d.layout},
      {"source_root", d.root},
      {"units", "mm"},
      {"counts",
       {{"identities", N},
        {"expressions", d.expressions.size()},
        {"meshes", M},
        {"vertices", V},
        {"faces", F},
        {"expression_targets", T},
        {"augmented", A}}},
      {"grid", d.grid},
      {"identities", d.identities},
      {"expressions", d.expressions},
      {"split", split_section(a, o)},
      {"source_files", files},
      {"reference",
       {{"vertices", "reference.npy"},
        {"faces", "faces.npy"},
        {"obj", "reference.obj"},
        {"definition", "mean neutral (M_id) of the training identities"}}},
      {"expression_targets", d.grid ? "fwh: M_exp(j) = mean over training identities of M(., j); G_exp = DR(M_exp)"
                                    : "coma: G_exp(k) = G_mean + G(k) - G(M_id of k); M_exp = decode(G_exp)"},
      {"statistics",
       {{"min", "norm_min.npy"}, {"max", "norm_max.npy"}, {"range", {-0.9, 0.9}}, {"computed_from", a.stats_from}}},
      {"augmentation",
       {{"count", A},
        {"m", m},
        {"seed", o.seed},
        {"r", {0.5, 1.2}},
        {"theta", {0.0, 1.5707963267948966}},
        {"signs", o.augment_signed ? "random" : "positive"},
        {"definition",
         "paper §3.4 (docs/data.md, Augmentation): sum_k a_k G(M_id of aug_sources[k]), decoded and re-encoded"}}},
      {"decimation",
       {{"requested_vertices", o.vertices},
        {"original_vertices", d.original_vertices},
        {"kept_vertices", d.kept_vertices}}},
      {"arguments",
       {{"data", o.data},
        {"layout", o.layout},
        {"test_identities", o.test_identities},
        {"augment", o.augment},
        {"vertices", o.vertices},
        {"seed", o.seed},
        {"coma_neutral", o.coma_neutral},
        {"coma_frame_step", o.coma_frame_step},
        {"command_line", o.command_line}}},
      {"arrays", arrays},
  };
  if (!a.front_face.empty())
    manifest["front_face"] = {{"file", "front_face.npy"},
                              {"source", "front_face.txt of the dataset"},
                              {"listed", a.front_face_listed},
                              {"vertices", a.front_face.size()},
                              {"definition", "vertices of the front face (0-based, ascending) for the authors' "
                                             "evaluation protocol; optional"}};
  write_file_atomic(dir + "/manifest.json", manifest.dump(1) + "\n");
}

}  // namespace mg::data
