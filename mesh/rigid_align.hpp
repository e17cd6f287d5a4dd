#pragma once
// Rigid (optionally similarity) alignment: Kabsch / orthogonal Procrustes via Eigen's 3x3 SVD.
#include <vector>

#include <Eigen/Core>

#include "mesh/types.hpp"

namespace mg::mesh {

// y ≈ s · R · x + t for every row x of a #V by 3 array (row vectors: y = s · x · Rᵀ + t).
struct RigidTransform {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();    // proper rotation, det(R) = +1
  Eigen::RowVector3d t = Eigen::RowVector3d::Zero();  // translation, same units as the positions
  double s = 1.0;                                     // uniform scale, 1 unless with_scale
};

// The transform minimising Σ_{i ∈ subset} ‖s R X_i + t − Y_i‖².
//   X, Y     #V by 3 positions (same #V; row i of X corresponds to row i of Y).
//   subset   vertex indices used for the fit (each in [0, #V), at least 3 affinely independent
//            points); empty = all vertices. Duplicates count twice.
//   with_scale  also fit the uniform scale s (Umeyama 1991); otherwise s = 1.
// Reflection guard: when the best orthogonal matrix is a reflection (det < 0), the sign of the
// smallest singular direction is flipped, so R is always the best *proper* rotation.
// Throws mg::Error on mismatched shapes, out-of-range indices, non-finite input, or fewer than
// 3 points / a collinear point set (the rotation would not be determined).
RigidTransform rigid_align(const Vertices& X, const Vertices& Y, const std::vector<int>& subset = {},
                           bool with_scale = false);

// Rows of X mapped by T: #V by 3.
Vertices apply_rigid(const RigidTransform& T, const Vertices& X);

// X moved onto Y: apply_rigid(rigid_align(X, Y, subset, with_scale), X).
Vertices align_to(const Vertices& X, const Vertices& Y, const std::vector<int>& subset = {}, bool with_scale = false);

}  // namespace mg::mesh
