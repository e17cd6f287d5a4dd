#include "models/data/ict_model.hpp"

#include <climits>
#include <cmath>
#include <cstdlib>
#include <sys/stat.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "autograd/base/error.hpp"
#include "autograd/base/json_file.hpp"
#include "autograd/base/npy.hpp"
#include "mesh/io.hpp"

namespace mg::data {

namespace {

bool is_dir(const std::string& p) {
  struct stat st {};
  return ::stat(p.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

// (K, V, 3) float32 -> K matrices #V by 3 (double), checking V against the mesh and finiteness.
std::vector<mesh::Vertices> read_offsets(const std::string& path, int64_t vertices) {
  auto a = read_npy<double>(path, {-1, vertices, 3});
  std::vector<mesh::Vertices> out(size_t(a.shape[0]), mesh::Vertices(vertices, 3));
  for (int64_t k = 0; k < a.shape[0]; ++k) {
    const double* src = a.data.data() + k * vertices * 3;
    for (int64_t i = 0; i < vertices * 3; ++i)
      if (!std::isfinite(src[i])) throw Error(msg(path, ": non-finite value in mode ", k, ", vertex ", i / 3));
    std::copy(src, src + vertices * 3, out[size_t(k)].data());
  }
  return out;
}

std::vector<std::string> names(const nlohmann::json& meta, const std::string& path, const char* key, size_t expected) {
  if (!meta.contains(key) || !meta[key].is_array()) throw Error(msg(path, ": missing array '", key, "'"));
  std::vector<std::string> out;
  for (auto& n : meta[key]) {
    if (!n.is_string()) throw Error(msg(path, ": '", key, "' must hold strings, found ", printable(n.dump())));
    out.push_back(n.get<std::string>());
  }
  if (out.size() != expected)
    throw Error(msg(path, ": '", key, "' has ", out.size(), " names but the .npy file holds ", expected, " modes"));
  return out;
}

}  // namespace

int IctModel::expression_index(const std::string& name) const {
  for (size_t e = 0; e < expression_names.size(); ++e)
    if (expression_names[e] == name) return int(e);
  throw Error(msg(dir, "/meta.json: no expression named '", printable(name), "'"));
}

std::string default_ict_dir() {
  if (const char* env = std::getenv("MESHGRAD_ICT_DIR")) return env;
  // The binary lives in <build>/bin or <prefix>/bin; the data in the source tree or <prefix>/share.
  char buf[PATH_MAX];
  ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n > 0) {
    std::string exe(buf, size_t(n));
    std::string bin = exe.substr(0, exe.find_last_of('/'));
    for (const char* rel :
         {"/../../data/ict-face", "/../data/ict-face", "/../share/meshgrad/data/ict-face", "/../../../data/ict-face"})
      if (is_dir(bin + rel)) return bin + rel;
  }
  return "data/ict-face";
}

IctModel load_ict_model(const std::string& dir) {
  if (!is_dir(dir))
    throw Error(msg(dir, ": the ICT face model folder does not exist (set --model or MESHGRAD_ICT_DIR)"));
  IctModel m;
  m.dir = dir;
  m.neutral = mesh::read_mesh(dir + "/neutral.obj");
  const int64_t V = m.neutral.V.rows();
  if (V == 0 || m.neutral.F.rows() == 0) throw Error(msg(dir, "/neutral.obj: empty mesh"));
  m.identity = read_offsets(dir + "/identity.npy", V);
  m.expression = read_offsets(dir + "/expression.npy", V);

  const std::string meta_path = dir + "/meta.json";
  const nlohmann::json meta = read_json_file(meta_path, "the ICT model's metadata (names, vertex count, source)");
  if (meta.contains("vertex_count") && meta["vertex_count"] != V)
    throw Error(msg(meta_path, ": vertex_count ", printable(meta["vertex_count"].dump()), " but neutral.obj has ", V,
                    " vertices"));
  m.identity_names = names(meta, meta_path, "identity_names", m.identity.size());
  m.expression_names = names(meta, meta_path, "expression_names", m.expression.size());
  if (meta.contains("source")) m.source = meta["source"].dump();
  return m;
}

}  // namespace mg::data
