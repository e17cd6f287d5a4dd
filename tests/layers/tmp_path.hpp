#pragma once
// The scratch file the layers tests write for `name`: one per name and test process, under /tmp.
#include <string>
#include <unistd.h>

namespace mg::test {
inline std::string tmp_path(const std::string& name) {
  return "/tmp/meshgrad-test-layers-" + std::to_string(::getpid()) + "-" + name;
}
}  // namespace mg::test
