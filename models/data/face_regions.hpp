#pragma once
// Regions of the generic ICT face that `meshgrad synth` needs, found from its geometry at full
// resolution (docs/data.md, "Performer variation" and "front_face.txt"):
//   - landmarks: eye centres and mouth centre (centroids of the eye / mouth hole boundary loops),
//     nose tip (the vertex with the largest z), ears (|x| ≥ 0.9 · max |x|);
//   - the jaw hinge: a left–right axis (parallel to x) through a point just in front of the ears
//     at ear height, and a per-vertex weight b ∈ [0, 1] saying how much of the jaw's rotation a
//     vertex follows (1 on chin and lower lip, 0 above the upper lip, on the ears and behind the
//     hinge), from ICT's own jawOpen blendshape;
//   - the front face: the vertices within a sphere about the nose tip (forehead to chin, cheeks,
//     nose, mouth, eyes; not the ears, the neck or the scalp).
// Axes as in the ICT model: +y up, +z out of the face, +x the subject's left.
#include <vector>

#include <Eigen/Core>

#include "mesh/types.hpp"
#include "models/data/ict_model.hpp"

namespace mg::data {

struct FaceLandmarks {
  Eigen::Vector3d eye_left, eye_right;  // centroids of the two eye-hole loops (x > 0: subject's left)
  Eigen::Vector3d mouth;                // centroid of the mouth-hole loop
  Eigen::Vector3d nose_tip;             // position of the vertex with the largest z
  int nose_tip_vertex = -1;
  std::vector<int> ears;  // vertices with |x| ≥ kEarFraction · max |x|, ascending
  double eye_mouth = 0;   // eye-centre y − mouth-centre y (the face's vertical scale)
};

constexpr double kEarFraction = 0.9;
// Hinge point = (0, ȳ_ears − kHingeBelowEars · eye_mouth, max z_ears + kHingeInFrontOfEars · eye_mouth).
constexpr double kHingeBelowEars = 0.1;
constexpr double kHingeInFrontOfEars = 0.15;
// Jaw weight: m = |jawOpen_v| / max_v |jawOpen_v|, b = smoothstep((m − lo) / (hi − lo)), b = 0 behind the hinge.
constexpr double kJawWeightLo = 0.1, kJawWeightHi = 0.7;
// Front face: |p − nose tip| ≤ kFrontFaceRadius · eye_mouth.
constexpr double kFrontFaceRadius = 1.6;

// Throws mg::Error unless the mesh has the ICT face's 4 boundary loops (outline, mouth, 2 eyes).
FaceLandmarks find_face_landmarks(const mesh::Mesh& generic);

struct JawHinge {
  Eigen::Vector3d point;                    // generic face's hinge point (x = 0); the axis is +x through it
  std::vector<Eigen::Vector3d> mode_shift;  // per identity mode k: the hinge's shift per unit weight (x = 0)
  Eigen::VectorXd weight;                   // #V blend weights b ∈ [0, 1]
};

// From the model at full resolution (any units; synth passes millimetres). The hinge of an
// identity neutral + Σ w_k identity[k] is point + Σ w_k mode_shift[k]: it moves with the mean of
// the ear vertices, so each identity's jaw turns about its own joint.
JawHinge find_jaw_hinge(const IctModel& model, const FaceLandmarks& landmarks);

// The front-face mask at the model's resolution: ascending vertex indices.
std::vector<int> front_face_vertices(const mesh::Vertices& generic, const FaceLandmarks& landmarks);

// p' = hinge + R_x(b_v · angle)(p − hinge) for every vertex v (angle in radians, positive opens
// the jaw: the chin moves down and back). b_v = 1: a rigid rotation; b_v = 0: unchanged.
mesh::Vertices rotate_jaw(const mesh::Vertices& V, const Eigen::Vector3d& hinge, const Eigen::VectorXd& weight,
                          double angle);

}  // namespace mg::data
