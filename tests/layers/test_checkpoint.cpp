// Checkpoints: bit-identical round trip of parameters and Adam state, metadata, and clear errors
// for a truncated file, a wrong shape, a missing and an unexpected tensor.
#include <doctest/doctest.h>

#include <cstring>
#include <fstream>
#include <sstream>
#include <unistd.h>
#include <vector>

#include "tmp_path.hpp"
#include "layers/checkpoint.hpp"
#include "layers/linear.hpp"

using namespace mg;
using ag::Tensor;
using ag::Var;

namespace {

using mg::test::tmp_path;

struct Model {
  nn::ParamStore<float> store;
  nn::Linear<float> a, b;
  Model(uint64_t seed, int64_t hidden = 6, bool extra_layer = false) {
    ag::Rng rng(seed);
    a = nn::Linear<float>(store, "m.a", 4, hidden, rng);
    b = nn::Linear<float>(store, "m.b", hidden, 2, rng);
    if (extra_layer) nn::Linear<float>(store, "m.c", 2, 2, rng);
    store.allocate();
  }
};

// A few real Adam steps so that m, v and t are all non-trivial.
void train_a_bit(Model& m, nn::Adam<float>& adam) {
  ag::Rng rng(3);
  Var<float> x = ag::constant(ag::randn<float>({5, 4}, rng));
  for (int s = 0; s < 3; ++s) {
    m.store.zero_grad();
    ag::backward(ag::mean(ag::square(m.b(ag::tanh(m.a(x))))));
    adam.step();
  }
}

bool same_bytes(const float* a, const float* b, int64_t n) { return std::memcmp(a, b, sizeof(float) * size_t(n)) == 0; }

}  // namespace

TEST_CASE("checkpoint: round trip is bit-identical for parameters and Adam state, and keeps the metadata") {
  const std::string path = tmp_path("ckpt.safetensors");
  Model m(1);
  nn::Adam<float> adam(m.store, {});
  train_a_bit(m, adam);
  nn::CheckpointMeta meta;
  meta.config = {{"latent", 50}, {"stage", "id"}};
  meta.step = 1234;
  meta.epoch = 7;
  meta.seed = 42;
  std::map<std::string, Tensor<float>> extra{{"norm.min", Tensor<float>({3}, -1.5f)}};
  nn::save_checkpoint(path, m.store, &adam, meta, extra);

  Model back(2);  // different initial values
  nn::Adam<float> adam2(back.store, {});
  std::map<std::string, Tensor<float>> extra2;
  nn::CheckpointMeta got = nn::load_checkpoint(path, back.store, &adam2, &extra2);
  CHECK(same_bytes(m.store.values(), back.store.values(), m.store.arena_size()));
  CHECK(same_bytes(adam.m().data(), adam2.m().data(), m.store.arena_size()));
  CHECK(same_bytes(adam.v().data(), adam2.v().data(), m.store.arena_size()));
  CHECK(adam2.steps() == adam.steps());
  CHECK(got.config == meta.config);
  CHECK(got.step == 1234);
  CHECK(got.epoch == 7);
  CHECK(got.seed == 42);
  CHECK(got.git_revision == mg::build_revision());
  // The build's revision: 12 hex digits from git, or "unknown" outside a checkout (never empty).
  const std::string rev = mg::build_revision();
  CHECK((rev == "unknown" || (rev.size() == 12 && rev.find_first_not_of("0123456789abcdef") == std::string::npos)));
  REQUIRE(extra2.count("norm.min") == 1);
  CHECK(extra2["norm.min"][2] == -1.5f);

  // The file is plain safetensors: read one parameter with a minimal reader of the layout.
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string bytes = ss.str();
  uint64_t n = 0;
  for (int i = 0; i < 8; ++i) n |= uint64_t(uint8_t(bytes[size_t(i)])) << (8 * i);
  auto header = nlohmann::json::parse(bytes.substr(8, size_t(n)));
  CHECK(header["__metadata__"]["epoch"] == "7");
  auto& e = header["m.b.weight"];
  CHECK(e["dtype"] == "F32");
  CHECK(e["shape"] == nlohmann::json::array({6, 2}));
  const size_t begin = 8 + size_t(n) + e["data_offsets"][0].get<size_t>();
  CHECK(std::memcmp(bytes.data() + begin, m.b.weight().var().value().data(), 12 * sizeof(float)) == 0);

  // Parameters only (an inference load): the optimiser state is skipped.
  Model infer(3);
  nn::load_checkpoint<float>(path, infer.store, nullptr);
  CHECK(same_bytes(m.store.values(), infer.store.values(), m.store.arena_size()));
  std::remove(path.c_str());
}

TEST_CASE("checkpoint: truncated file, wrong shape, missing and unexpected tensors give clear errors") {
  const std::string path = tmp_path("ckpt-err.safetensors");
  Model m(1);
  nn::save_checkpoint<float>(path, m.store, nullptr, {});

  Model wide(1, 7);  // hidden 7 instead of 6
  CHECK_THROWS_WITH_AS(nn::load_checkpoint<float>(path, wide.store, nullptr),
                       doctest::Contains("tensor 'm.a.bias' has shape [6], expected [7]"), mg::Error);
  Model more(1, 6, true);  // has m.c.*, which the file lacks
  CHECK_THROWS_WITH_AS(nn::load_checkpoint<float>(path, more.store, nullptr),
                       doctest::Contains("tensor 'm.c.bias' is missing"), mg::Error);
  nn::Adam<float> adam(more.store, {});
  CHECK_THROWS_WITH_AS(nn::load_checkpoint<float>(path, more.store, &adam), doctest::Contains("no optimiser state"),
                       mg::Error);

  const std::string big = tmp_path("ckpt-big.safetensors");
  nn::save_checkpoint<float>(big, more.store, nullptr, {});
  CHECK_THROWS_WITH_AS(nn::load_checkpoint<float>(big, m.store, nullptr),
                       doctest::Contains("tensor 'm.c.bias' is not a parameter of this model"), mg::Error);

  nn::ParamStore<double> dstore;  // same names, other dtype
  {
    ag::Rng rng(1);
    nn::Linear<double> a(dstore, "m.a", 4, 6, rng), b(dstore, "m.b", 6, 2, rng);
  }
  CHECK_THROWS_WITH_AS(nn::load_checkpoint<double>(path, dstore, nullptr),
                       doctest::Contains("tensor 'm.a.bias' has dtype F32, expected F64"), mg::Error);

  std::string bytes;
  {
    std::ifstream in(path, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    bytes = ss.str();
  }
  {
    std::ofstream out(path, std::ios::binary);
    out << bytes.substr(0, bytes.size() - 8);
  }
  CHECK_THROWS_WITH_AS(nn::load_checkpoint<float>(path, m.store, nullptr), doctest::Contains("out of range"),
                       mg::Error);
  CHECK_THROWS_WITH_AS(nn::load_checkpoint<float>(path, m.store, nullptr), doctest::Contains(path.c_str()), mg::Error);

  std::remove(path.c_str());
  std::remove(big.c_str());
}

namespace {

// PATH's checkpoint rewritten with metadata `key` set to `value` and, when `extra` is not empty,
// one more F32 tensor of that name.
void rewrite_checkpoint(const std::string& path, const std::string& key, const std::string& value,
                        const std::string& extra) {
  std::vector<std::vector<unsigned char>> data;
  nn::SafetensorsWriter w;
  {
    nn::SafetensorsReader r(path);
    for (auto& [k, v] : r.metadata()) w.set_metadata(k, k == key ? value : v);
    data.reserve(r.entries().size() + 1);
    for (auto& [name, e] : r.entries()) {
      data.emplace_back(e.end - e.begin);
      r.read(name, e.dtype, e.shape, data.back().data());
      w.add(name, e.dtype, e.shape, data.back().data());
    }
  }
  static const float one = 1.0f;
  if (!extra.empty()) w.add(extra, "F32", {1}, &one);
  w.write(path);
}

}  // namespace

TEST_CASE("checkpoint: names and metadata from the file are quoted as text, control bytes escaped") {
  const std::string path = tmp_path("ckpt-text.safetensors");
  Model m(1);
  nn::save_checkpoint<float>(path, m.store, nullptr, {});
  rewrite_checkpoint(path, "format", "\x1b[2Jmeshgrad", "");
  CHECK_THROWS_WITH_AS(nn::load_checkpoint<float>(path, m.store, nullptr),
                       doctest::Contains("format '\\x1b[2Jmeshgrad', expected"), mg::Error);
  nn::save_checkpoint<float>(path, m.store, nullptr, {});
  rewrite_checkpoint(path, "", "", "m.\x07\x1b[31mevil");
  CHECK_THROWS_WITH_AS(nn::load_checkpoint<float>(path, m.store, nullptr),
                       doctest::Contains("tensor 'm.\\x07\\x1b[31mevil' is not a parameter of this model"), mg::Error);
  nn::save_checkpoint<float>(path, m.store, nullptr, {});
  rewrite_checkpoint(path, "step", "12\x08\x08", "");
  CHECK_THROWS_WITH_AS(nn::load_checkpoint<float>(path, m.store, nullptr),
                       doctest::Contains("metadata 'step' is not an integer: '12\\x08\\x08'"), mg::Error);
  std::remove(path.c_str());
}
