// The safetensors writer/reader: a round trip, an independent reader written from the format
// description, and a clear error for each kind of damage.
#include <doctest/doctest.h>

#include <cstring>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "tmp_path.hpp"
#include "autograd/base/error.hpp"
#include "layers/safetensors.hpp"

using namespace mg;

namespace {

using mg::test::tmp_path;

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void spit(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out << bytes;
}

// A file with a given header text and data bytes, length field computed (or overridden).
std::string make_file(const std::string& header, const std::string& data, int64_t length_override = -1) {
  uint64_t n = length_override >= 0 ? uint64_t(length_override) : header.size();
  std::string s(8, '\0');
  for (int i = 0; i < 8; ++i) s[size_t(i)] = char((n >> (8 * i)) & 0xff);
  return s + header + data;
}

const std::vector<float> kA = {1.5f, -2.f, 3.25f, 0.f, 1e-30f, -7.f};
const std::vector<double> kB = {3.141592653589793, -1e300};

void write_sample(const std::string& path) {
  nn::SafetensorsWriter w;
  w.add("a.weight", {2, 3}, kA.data());
  w.add("b", {2}, kB.data());
  w.set_metadata("step", "42");
  w.write(path);
}

}  // namespace

TEST_CASE("safetensors: round trip and a tiny independent reader agree with the format description") {
  const std::string path = tmp_path("st-roundtrip.safetensors");
  write_sample(path);

  nn::SafetensorsReader r(path);
  CHECK(r.metadata("step") == "42");
  std::vector<float> a(6);
  r.read("a.weight", {2, 3}, a.data());
  CHECK(std::memcmp(a.data(), kA.data(), sizeof(float) * 6) == 0);

  // Independent reader: u64 little-endian N, N bytes of JSON, then the buffer at data_offsets.
  const std::string bytes = slurp(path);
  REQUIRE(bytes.size() >= 8);
  uint64_t n = 0;
  for (int i = 0; i < 8; ++i) n |= uint64_t(uint8_t(bytes[size_t(i)])) << (8 * i);
  CHECK((8 + n) % 8 == 0);  // the buffer starts 8-aligned
  auto header = nlohmann::json::parse(bytes.substr(8, size_t(n)));
  CHECK(header["__metadata__"]["step"] == "42");
  CHECK(header["a.weight"]["dtype"] == "F32");
  CHECK(header["a.weight"]["shape"] == nlohmann::json::array({2, 3}));
  CHECK(header["b"]["dtype"] == "F64");
  const size_t base = size_t(8 + n);
  auto off_a = header["a.weight"]["data_offsets"];
  auto off_b = header["b"]["data_offsets"];
  REQUIRE(off_a[1].get<size_t>() - off_a[0].get<size_t>() == 24);
  REQUIRE(off_b[1].get<size_t>() - off_b[0].get<size_t>() == 16);
  CHECK(base + off_b[1].get<size_t>() == bytes.size());
  for (size_t i = 0; i < 6; ++i) {
    float v;
    std::memcpy(&v, bytes.data() + base + off_a[0].get<size_t>() + 4 * i, 4);
    CHECK(v == kA[i]);
  }
  for (size_t i = 0; i < 2; ++i) {
    double v;
    std::memcpy(&v, bytes.data() + base + off_b[0].get<size_t>() + 8 * i, 8);
    CHECK(v == kB[i]);
  }
  std::remove(path.c_str());
}

TEST_CASE("safetensors: wrong shape, wrong dtype and missing tensor name the tensor and what differs") {
  const std::string path = tmp_path("st-mismatch.safetensors");
  write_sample(path);
  nn::SafetensorsReader r(path);
  std::vector<float> buf(16);
  CHECK_THROWS_WITH_AS(r.read("a.weight", {3, 2}, buf.data()),
                       doctest::Contains("tensor 'a.weight' has shape [2, 3], expected [3, 2]"), mg::Error);
  CHECK_THROWS_WITH_AS(r.read("b", {2}, buf.data()), doctest::Contains("tensor 'b' has dtype F64, expected F32"),
                       mg::Error);
  CHECK_THROWS_WITH_AS(r.read("c", {1}, buf.data()), doctest::Contains("tensor 'c' is missing"), mg::Error);
  CHECK_THROWS_WITH_AS(r.metadata("epoch"), doctest::Contains("metadata key 'epoch' is missing"), mg::Error);
  std::remove(path.c_str());
}

TEST_CASE("safetensors: damaged files give clear errors naming the file") {
  const std::string good = tmp_path("st-good.safetensors");
  write_sample(good);
  const std::string bytes = slurp(good);
  const std::string bad = tmp_path("st-bad.safetensors");

  spit(bad, bytes.substr(0, bytes.size() - 5));  // truncated inside the data
  CHECK_THROWS_WITH_AS(nn::SafetensorsReader{bad}, doctest::Contains("out of range"), mg::Error);
  CHECK_THROWS_WITH_AS(nn::SafetensorsReader{bad}, doctest::Contains(bad.c_str()), mg::Error);

  spit(bad, bytes.substr(0, 20));  // truncated inside the header
  CHECK_THROWS_WITH_AS(nn::SafetensorsReader{bad}, doctest::Contains("exceeds the file"), mg::Error);

  spit(bad, bytes.substr(0, 5));  // not even a length field
  CHECK_THROWS_WITH_AS(nn::SafetensorsReader{bad}, doctest::Contains("truncated"), mg::Error);

  spit(bad, make_file("{\"a\": [1, 2", ""));
  CHECK_THROWS_WITH_AS(nn::SafetensorsReader{bad}, doctest::Contains("not valid JSON"), mg::Error);

  spit(bad, make_file(R"({"t":{"dtype":"F32","shape":[4],"data_offsets":[0,16]}})", std::string(8, '\0')));
  CHECK_THROWS_WITH_AS(nn::SafetensorsReader{bad}, doctest::Contains("tensor 't': data_offsets [0, 16] out of range"),
                       mg::Error);

  spit(bad, make_file(R"({"t":{"dtype":"F32","shape":[3],"data_offsets":[0,8]}})", std::string(8, '\0')));
  CHECK_THROWS_WITH_AS(nn::SafetensorsReader{bad}, doctest::Contains("does not match its 8 data bytes"), mg::Error);

  spit(bad, make_file(R"({"t":{"dtype":"Q7","shape":[2],"data_offsets":[0,8]}})", std::string(8, '\0')));
  CHECK_THROWS_WITH_AS(nn::SafetensorsReader{bad}, doctest::Contains("unknown dtype"), mg::Error);

  // An absurd shape must be refused from the header alone, before anything is allocated.
  spit(bad, make_file(R"({"t":{"dtype":"F64","shape":[4611686018427387904, 4],"data_offsets":[0,8]}})",
                      std::string(8, '\0')));
  CHECK_THROWS_WITH_AS(nn::SafetensorsReader{bad}, doctest::Contains("tensor 't'"), mg::Error);

  spit(bad, make_file("{}", "", int64_t(1) << 40));  // length field far beyond the file
  CHECK_THROWS_WITH_AS(nn::SafetensorsReader{bad}, doctest::Contains("exceeds the file"), mg::Error);

  CHECK_THROWS_WITH_AS(nn::SafetensorsReader{tmp_path("does-not-exist")}, doctest::Contains("cannot open"), mg::Error);
  std::remove(good.c_str());
  std::remove(bad.c_str());
}
