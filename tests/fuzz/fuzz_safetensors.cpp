// libFuzzer target: layers/safetensors.hpp SafetensorsReader — open, validate the header, then read
// every tensor it accepted (with its own dtype and shape, and once with a wrong shape).
#include <vector>

#include "autograd/base/error.hpp"
#include "fuzz_util.hpp"
#include "layers/safetensors.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = fuzz::write_input("in.safetensors", data, size);
  try {
    mg::nn::SafetensorsReader r(path);
    for (auto& [name, e] : r.entries()) {
      // An accepted entry lies inside the file, so its buffer is bounded by the input size.
      if (e.end - e.begin > size) __builtin_trap();
      std::vector<unsigned char> buf(e.end - e.begin);
      r.read(name, e.dtype, e.shape, buf.data());
      try {
        auto wrong = e.shape;
        wrong.push_back(1);
        r.read(name, e.dtype, wrong, buf.data());
        __builtin_trap();  // a shape mismatch must be refused
      } catch (const mg::Error& e) { fuzz::refused(e); }
    }
    for (auto& [k, v] : r.metadata()) (void)r.metadata(k);
  } catch (const mg::Error& e) { fuzz::refused(e); }
  return 0;
}
