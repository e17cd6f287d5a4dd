#pragma once
// Shared by the commands that use a trained run: read a mesh and insist on the run's topology.
#include <string>

#include "mesh/io.hpp"
#include "models/infer/trained_model.hpp"

namespace mg::cli {

inline mesh::Vertices read_model_mesh(const model::TrainedModel& m, const std::string& path) {
  mesh::Mesh x = mesh::read_mesh(path);
  m.check_topology(x.V, x.F, path);
  return x.V;
}

inline void write_model_mesh(const model::TrainedModel& m, const std::string& path, const mesh::Vertices& V) {
  mesh::Mesh out;
  out.V = V;
  out.F = m.faces();
  mesh::write_mesh(path, out);
}

}  // namespace mg::cli
