#include "models/data/dataset_fwh.hpp"

#include <filesystem>
#include <regex>

#include "autograd/base/error.hpp"
#include "models/data/dataset_read.hpp"

namespace fs = std::filesystem;

namespace mg::data {

FaceDataset read_fwh(const std::string& root, const DatasetOptions& options) {
  std::error_code ec;
  if (!fs::is_directory(root, ec))
    throw Error(msg(root, ": not a folder (expected the fwh layout ROOT/Tester_i/Blendshape/shape_j.obj)"));
  const std::regex tester_re("Tester_([0-9]+)"), shape_re("shape_([0-9]+)\\.obj");
  int n_id = 0, max_tester = 0, n_exp = 0;
  for (auto& e : fs::directory_iterator(root)) {
    std::smatch m;
    std::string name = e.path().filename().string();
    if (!e.is_directory() || !std::regex_match(name, m, tester_re)) continue;
    ++n_id;
    max_tester = std::max(max_tester, std::stoi(m[1]));
    fs::path blend = e.path() / "Blendshape";
    if (!fs::is_directory(blend, ec)) throw Error(msg(blend.string(), ": missing folder"));
    for (auto& f : fs::directory_iterator(blend)) {
      std::string fname = f.path().filename().string();
      if (std::regex_match(fname, m, shape_re)) n_exp = std::max(n_exp, std::stoi(m[1]) + 1);
    }
  }
  if (n_id == 0)
    throw Error(msg(root, ": no Tester_<i> folders (expected the fwh layout ROOT/Tester_i/Blendshape/shape_j.obj)"));
  if (n_exp == 0) throw Error(msg(root, ": no shape_<j>.obj files under Tester_*/Blendshape"));

  FaceDataset d;
  d.layout = "fwh";
  d.root = root;
  d.grid = true;
  for (int i = 1; i <= max_tester; ++i) {
    std::string dir = "Tester_" + std::to_string(i);
    if (!fs::is_directory(fs::path(root) / dir, ec))
      throw Error(msg(root, "/", dir, ": missing folder (found Tester_ folders up to ", max_tester, ")"));
    d.identities.push_back(dir);
  }
  for (int j = 0; j < n_exp; ++j) d.expressions.push_back("shape_" + std::to_string(j));
  for (int i = 0; i < int(d.identities.size()); ++i) {
    d.identity_mesh.push_back(int(d.items.size()));
    for (int j = 0; j < n_exp; ++j) {
      std::string rel = d.identities[size_t(i)] + "/Blendshape/shape_" + std::to_string(j) + ".obj";
      if (!fs::is_regular_file(fs::path(root) / rel, ec))
        throw Error(msg(root, "/", rel, ": missing shape file (other testers have shape_0..shape_", n_exp - 1, ")"));
      d.items.push_back({i, j, rel});
    }
  }
  read_dataset_meshes(d, options);
  return d;
}

}  // namespace mg::data
