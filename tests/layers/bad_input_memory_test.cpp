// Resource limits: a .npy array or a safetensors checkpoint that would need more memory than this
// machine has is refused before anything is allocated, with a message giving the size it needs.
// The files are sparse (a valid header, then a hole up to the declared size), so they cost no disk.
#include <doctest/doctest.h>

#include <cstdio>
#include <cstdlib>
#include <string>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "autograd/base/error.hpp"
#include "autograd/base/npy.hpp"
#include "layers/safetensors.hpp"

namespace {

double machine_bytes() { return double(::sysconf(_SC_PHYS_PAGES)) * double(::sysconf(_SC_PAGE_SIZE)); }

struct SparseFile {
  std::string path;
  SparseFile(const std::string& name, const std::string& head, int64_t total) {
    const char* t = std::getenv("TMPDIR");
    path = std::string(t && *t ? t : "/tmp") + "/meshgrad-" + std::to_string(::getpid()) + "-" + name;
    std::FILE* f = std::fopen(path.c_str(), "wb");
    REQUIRE(f);
    REQUIRE(std::fwrite(head.data(), 1, head.size(), f) == head.size());
    std::fclose(f);
    REQUIRE(::truncate(path.c_str(), off_t(total)) == 0);
  }
  ~SparseFile() { std::remove(path.c_str()); }
};

// Four times the machine's memory, rounded to a multiple of 64 elements.
int64_t too_many_floats() { return int64_t(4 * machine_bytes() / 4 / 64) * 64; }

std::string error_of(void (*f)(const std::string&), const std::string& path) {
  try {
    f(path);
  } catch (const mg::Error& e) { return e.what(); }
  return "";
}

}  // namespace

TEST_CASE("bad input: a .npy array larger than the machine's memory is refused with its size") {
  const int64_t n = too_many_floats();
  std::string h = "{'descr': '<f4', 'fortran_order': False, 'shape': (" + std::to_string(n) + ",), }";
  h.append((64 - (10 + h.size() + 1) % 64) % 64, ' ');
  h += '\n';
  std::string head = std::string("\x93NUMPY\x01\x00", 8) + char(h.size() & 0xff) + char(h.size() >> 8) + h;
  SparseFile f("huge.npy", head, int64_t(head.size()) + 4 * n);
  const std::string err = error_of([](const std::string& p) { mg::read_npy<float>(p); }, f.path);
  CHECK(err.find(f.path) != std::string::npos);
  CHECK(err.find("more than this machine's memory") != std::string::npos);
  // The size it would need, in GB, is in the message.
  CHECK(err.find(std::to_string(int64_t(4 * double(n) / 1e9))) != std::string::npos);
}

TEST_CASE("bad input: a .npy header declaring 10^15 elements in a small file gives the bytes it needs") {
  std::string h = "{'descr': '<f8', 'fortran_order': False, 'shape': (1000000000, 1000000), }";
  h.append((64 - (10 + h.size() + 1) % 64) % 64, ' ');
  h += '\n';
  std::string head = std::string("\x93NUMPY\x01\x00", 8) + char(h.size() & 0xff) + char(h.size() >> 8) + h;
  SparseFile f("declared.npy", head, int64_t(head.size()) + 64);
  const std::string err = error_of([](const std::string& p) { mg::read_npy<double>(p); }, f.path);
  CHECK(err.find(f.path) != std::string::npos);
  CHECK(err.find("needs 8000000000000000 bytes") != std::string::npos);
}

TEST_CASE("bad input: a safetensors checkpoint larger than the machine's memory is refused with its size") {
  const int64_t n = too_many_floats();
  nlohmann::json hdr = {{"w", {{"dtype", "F32"}, {"shape", {n}}, {"data_offsets", {0, 4 * n}}}}};
  std::string text = hdr.dump();
  text.append((8 - text.size() % 8) % 8, ' ');
  std::string head(8, '\0');
  for (int i = 0; i < 8; ++i) head[size_t(i)] = char((uint64_t(text.size()) >> (8 * i)) & 0xff);
  head += text;
  SparseFile f("huge.safetensors", head, int64_t(head.size()) + 4 * n);
  const std::string err = error_of([](const std::string& p) { mg::nn::SafetensorsReader r(p); }, f.path);
  CHECK(err.find(f.path) != std::string::npos);
  CHECK(err.find("more than this machine's") != std::string::npos);
  CHECK(err.find(std::to_string(4 * n) + " bytes") != std::string::npos);
}

TEST_CASE("bad input: an absurd .npy or safetensors header length is refused before the header is allocated") {
  // A format-2.0 .npy whose 4-byte header length says 4 GB - 1, in a (sparse) file that long.
  const std::string npy = std::string("\x93NUMPY\x02\x00\xff\xff\xff\xff", 12) + "{'descr': '<f4'";
  SparseFile n("absurd-header.npy", npy, int64_t(12) + 0xffffffffLL + 64);
  const std::string err = error_of([](const std::string& p) { mg::read_npy<float>(p); }, n.path);
  CHECK(err.find(n.path) != std::string::npos);
  CHECK_MESSAGE(err.find(".npy header length 4294967295 is absurd (limit 1048576 bytes)") != std::string::npos, err);
  // A safetensors header length of 2^31 in a file that long: refused by the limit, not parsed.
  std::string st(8, '\0');
  st[3] = char(0x80);
  st += "{\"w\":";
  SparseFile s("absurd-header.safetensors", st, int64_t(8) + (int64_t(1) << 31) + 64);
  const std::string err2 = error_of([](const std::string& p) { mg::nn::SafetensorsReader r(p); }, s.path);
  CHECK(err2.find(s.path) != std::string::npos);
  CHECK_MESSAGE(err2.find("header length 2147483648 is absurd") != std::string::npos, err2);
}
