// libFuzzer target: models/net/model_config.hpp load_config (JSON text -> strict JsonFields parsing).
// An accepted config must survive the documented round trip parse_config(to_json(c)).
#include "autograd/base/error.hpp"
#include "fuzz_util.hpp"
#include "models/net/model_config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = fuzz::write_input("config.json", data, size);
  try {
    mg::model::Config c = mg::model::load_config(path);
    nlohmann::json j = mg::model::to_json(c);
    mg::model::Config d = mg::model::parse_config(j, "round-trip");
    if (mg::model::to_json(d) != j) __builtin_trap();
  } catch (const mg::Error& e) { fuzz::refused(e); }
  return 0;
}
