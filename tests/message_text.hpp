#pragma once
// Whether an error message is text: no byte of it needed escaping by mg::printable (control bytes
// other than newlines, DEL, malformed UTF-8). Whatever garbage a file held, a message that quotes it
// must pass (tests/cli/bad_input_test.cpp for the bad-input corpus, tests/fuzz/ for every refusal).
#include <string>

#include "autograd/base/error.hpp"

namespace mg::test {

inline bool is_message_text(const std::string& m) {
  std::string expected;  // what printable makes of a text: backslashes doubled, newlines as \x0a
  for (char c : m) expected += c == '\\' ? "\\\\" : c == '\n' ? "\\x0a" : std::string(1, c);
  return mg::printable(m, m.size()) == expected;
}

}  // namespace mg::test
