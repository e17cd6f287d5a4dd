// libFuzzer target: mesh/io.hpp read_mesh with validation. The first byte picks the format
// (OBJ, PLY, OFF) so one corpus covers all three; the rest is the file. An accepted mesh must
// satisfy what validation promises (indices in range, finite coordinates).
#include "autograd/base/error.hpp"
#include "fuzz_util.hpp"
#include "mesh/io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const char* ext[3] = {"obj", "ply", "off"};
  const std::string path = fuzz::write_input(std::string("in.") + ext[data[0] % 3], data + 1, size - 1);
  try {
    mg::mesh::Mesh m = mg::mesh::read_mesh(path);
    if (m.F.rows() == 0 || !m.V.allFinite()) __builtin_trap();
    if (m.F.minCoeff() < 0 || m.F.maxCoeff() >= m.V.rows()) __builtin_trap();
    if (m.C.rows() != 0 && m.C.rows() != m.V.rows()) __builtin_trap();
  } catch (const mg::Error& e) { fuzz::refused(e); }
  return 0;
}
