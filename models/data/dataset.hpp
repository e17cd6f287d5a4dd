#pragma once
// A face dataset as `meshgrad prepare` sees it: meshes of one shared topology, each labelled with
// an identity and an expression, and for every identity the mesh that stands for it (M_id).
//   fwh:  a full grid, mesh k = i·E + j is identity i, expression j; expression 0 is neutral.
//   coma: identities are subjects, expression labels are sequence names; M_id is a chosen frame.
#include <string>
#include <vector>

#include "mesh/types.hpp"

namespace mg::data {

struct DatasetItem {
  int identity = 0;    // index into FaceDataset::identities
  int expression = 0;  // index into FaceDataset::expressions
  std::string file;    // source file, relative to FaceDataset::root
};

struct FaceDataset {
  std::string layout;                    // "fwh" or "coma"
  std::string root;                      // the folder that was read
  std::vector<std::string> identities;   // N names in dataset order (Tester_1.. / sorted subjects)
  std::vector<std::string> expressions;  // labels (shape_0.. / sorted sequence names)
  std::vector<DatasetItem> items;        // one per mesh
  std::vector<mesh::Vertices> V;         // one #V by 3 array per item, millimetres
  mesh::Faces F;                         // #F by 3, shared by every mesh
  std::vector<int> identity_mesh;        // N: the item that is identity i's M_id (its neutral)
  bool grid = false;                     // fwh: items are the full N × E grid in row-major order
  std::vector<int> kept_vertices;        // if decimated on reading: the kept original vertex indices
  int original_vertices = 0;             // vertex count of the files
};

struct DatasetOptions {
  int vertices = 0;  // 0: keep every vertex; else decimate the first mesh once and apply to all
  int threads = 0;   // OpenMP threads for parsing (0: default)
  bool quiet = true;
};

// "a2" < "a10": digit runs compare as numbers, then the strings as a tie-break.
bool natural_less(const std::string& a, const std::string& b);

}  // namespace mg::data
