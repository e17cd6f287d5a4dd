#pragma once
// The ICT-FaceKit model the project ships (data/ict-face), which the mesh and data tests read.
#include <string>

namespace mg::test {
inline const std::string kIct = std::string(MESHGRAD_SOURCE_DIR) + "/data/ict-face";
inline const std::string kNeutral = kIct + "/neutral.obj";
}  // namespace mg::test
