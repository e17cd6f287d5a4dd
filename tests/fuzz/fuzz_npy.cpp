// libFuzzer target: autograd/base/npy.hpp read_npy, as float (conversion path) and as int64 (the other
// element size), plus the shape-checked overload.
#include "autograd/base/error.hpp"
#include "autograd/base/npy.hpp"
#include "fuzz_util.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = fuzz::write_input("in.npy", data, size);
  try {
    auto a = mg::read_npy<float>(path);
    if (int64_t(a.data.size()) != a.size()) __builtin_trap();  // the reader's own invariant
  } catch (const mg::Error& e) { fuzz::refused(e); }
  try {
    mg::read_npy<int64_t>(path, {-1, 3});
  } catch (const mg::Error& e) { fuzz::refused(e); }
  return 0;
}
