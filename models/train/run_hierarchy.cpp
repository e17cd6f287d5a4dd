#include "models/train/run_hierarchy.hpp"

#include <filesystem>

#include "autograd/base/error.hpp"
#include "models/train/run_files.hpp"

namespace mg::model {

std::shared_ptr<const mesh::MeshHierarchy> run_hierarchy(const std::string& run, const ModelConfig& m,
                                                         const mesh::Vertices& V, const mesh::Faces& F, bool build) {
  const std::string path = run_files::in_run(run, run_files::kHierarchy);
  const mesh::SamplingOptions want = sampling_options(m);
  if (!std::filesystem::exists(path)) {
    if (!build) throw Error(msg(path, ": missing; a coma run keeps its mesh hierarchy here (train writes it)"));
    return std::make_shared<const mesh::MeshHierarchy>(mesh::build_hierarchy(V, F, want));
  }
  auto h = std::make_shared<const mesh::MeshHierarchy>(mesh::load_hierarchy(path));
  mesh::check_hierarchy_topology(*h, V.rows(), F, path);
  if (h->factor != want.factor || int(h->levels.size()) != want.levels + 1)
    throw Error(msg(path, ": factor ", h->factor, " with ", h->levels.size() - 1,
                    " levels, but the model's config has model.sampling_factor ", want.factor, " and ", want.levels,
                    " model.coma_filters"));
  return h;
}

}  // namespace mg::model
