#pragma once
// The plain arrays every geometry function takes and returns (libigl style).
// Row-major, so that V.data() is x0 y0 z0 x1 ... — the layout of a (#V, 3) .npy file.
#include <Eigen/Core>

namespace mg::mesh {

using Vertices = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;  // #V by 3 positions
using Faces = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;        // #F by 3 vertex indices, 0-based, CCW
using Colors = Eigen::Matrix<unsigned char, Eigen::Dynamic, 3, Eigen::RowMajor>;  // #V by 3 RGB, or empty
using Features =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;  // #V by d per-vertex features (DR: d = 9)

struct Mesh {
  Vertices V;
  Faces F;
  Colors C;  // optional per-vertex colours (PLY)
};

}  // namespace mg::mesh
