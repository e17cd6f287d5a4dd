#pragma once
// What every fuzz target shares: the readers take paths, so each input is written to a file in a
// per-process scratch folder (under $TMPDIR, removed at exit). mg::Error is the readers' documented
// way to refuse input; anything else escaping (std::bad_alloc, std::out_of_range, a crash, a
// sanitizer report, an allocation above libFuzzer's -malloc_limit_mb) is a finding, and so is a
// refusal whose message carries raw input bytes (refused()).
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <unistd.h>

#include "autograd/base/error.hpp"
#include "tests/message_text.hpp"

namespace fuzz {

// Held by a pointer that is never freed, so the exit handler still sees it after static destruction.
inline const std::string& scratch() {
  static const std::string* dir = [] {
    const char* t = std::getenv("TMPDIR");
    std::string tmpl = std::string(t && *t ? t : "/tmp") + "/meshgrad-fuzz-XXXXXX";
    if (!::mkdtemp(tmpl.data())) std::abort();
    auto* d = new std::string(tmpl);
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(scratch(), ec);
    });
    return d;
  }();
  return *dir;
}

inline std::string write_input(const std::string& name, const uint8_t* data, size_t size) {
  std::string path = scratch() + "/" + name;
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (size && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  return path;
}

// Every caught mg::Error goes through here: its message must be text (mg::printable at each quote).
inline void refused(const mg::Error& e) {
  if (!mg::test::is_message_text(e.what())) __builtin_trap();
}

}  // namespace fuzz
