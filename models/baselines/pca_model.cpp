#include "models/baselines/pca_model.hpp"

#include <algorithm>

#include "autograd/base/error.hpp"
#include "models/baselines/dense_solvers.hpp"

namespace mg::baselines {

PcaModel fit_pca(const Eigen::MatrixXd& meshes, int rank) {
  if (meshes.cols() < 2)
    throw Error(msg("fit_pca: ", meshes.cols(), " meshes, expected >= 2 (a mean and at least one direction)"));
  if (meshes.rows() == 0 || meshes.rows() % 3 != 0)
    throw Error(msg("fit_pca: meshes has ", meshes.rows(), " rows, expected 3V (x y z per vertex)"));
  if (rank < 1) throw Error(msg("fit_pca: rank ", rank, ", expected >= 1"));
  if (!meshes.allFinite()) throw Error("fit_pca: meshes contain a non-finite coordinate");
  PcaModel m;
  m.n_vertices = int(meshes.rows() / 3);
  // N centred meshes span at most N - 1 directions: more would only be filler.
  m.rank = int(std::min<Eigen::Index>({rank, meshes.cols() - 1, meshes.rows()}));
  m.mean = meshes.rowwise().mean();
  m.U = principal_directions(meshes.colwise() - m.mean, m.rank, m.sigma, "fit_pca");
  return m;
}

Eigen::VectorXd pca_fit_mesh(const PcaModel& m, const Eigen::VectorXd& mesh) {
  if (mesh.size() != m.mean.size())
    throw Error(msg("pca_fit_mesh: mesh of length ", mesh.size(), ", expected 3V = ", m.mean.size()));
  if (!mesh.allFinite()) throw Error("pca_fit_mesh: mesh contains a non-finite coordinate");
  // Orthonormal columns make U^T the least-squares solve: no factorisation needed.
  return m.U.transpose() * (mesh - m.mean);
}

Eigen::VectorXd pca_reconstruct(const PcaModel& m, const Eigen::VectorXd& coefficients) {
  if (coefficients.size() != m.rank)
    throw Error(msg("pca_reconstruct: ", coefficients.size(), " coefficients, expected the rank ", m.rank));
  return m.mean + m.U * coefficients;
}

}  // namespace mg::baselines
