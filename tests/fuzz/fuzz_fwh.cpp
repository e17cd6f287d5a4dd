// libFuzzer target: models/data/dataset_fwh.hpp read_fwh on a 1-identity x 2-expression folder whose
// neutral is a fixed valid mesh and whose shape_1.obj is the input: exercises the OBJ reader inside
// the dataset reader, the same-topology check and the per-item error collection.
#include "autograd/base/error.hpp"
#include "fuzz_util.hpp"
#include "models/data/dataset_fwh.hpp"

namespace {
// A tetrahedron: closed, consistently oriented, 4 vertices, 4 faces.
const char kNeutral[] = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
                        "f 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n";
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string root = [] {
    fuzz::write_input("fwh/Tester_1/Blendshape/shape_0.obj", reinterpret_cast<const uint8_t*>(kNeutral),
                      sizeof kNeutral - 1);
    return fuzz::scratch() + "/fwh";
  }();
  fuzz::write_input("fwh/Tester_1/Blendshape/shape_1.obj", data, size);
  try {
    mg::data::DatasetOptions o;
    o.threads = 1;
    mg::data::FaceDataset d = mg::data::read_fwh(root, o);
    if (d.items.size() != 2 || d.V.size() != 2 || d.V[1].rows() != 4) __builtin_trap();
  } catch (const mg::Error& e) { fuzz::refused(e); }
  return 0;
}
