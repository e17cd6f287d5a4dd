#pragma once
// Reading a whole input file, with the one error behaviour every reader of ours shares: the
// message names the file and why it cannot be read, and who is to blame decides the exception
// (a config the user wrote -> UsageError, exit 2; a data file -> Error, exit 1; error.hpp).
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "autograd/base/error.hpp"

namespace mg {

enum class Blame { Usage, Data };

[[noreturn]] inline void fail(Blame blame, const std::string& message) {
  if (blame == Blame::Usage) throw UsageError(message);
  throw Error(message);
}

// The file's bytes. A missing, unreadable or directory path is refused by name; `what`, when
// given, says what the file should have been ("; expected a model configuration").
inline std::string read_file(const std::string& path, Blame blame = Blame::Data, const std::string& what = "") {
  const std::string expected = what.empty() ? "" : "; expected " + what;
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) fail(blame, msg(path, ": cannot open (is a directory)", expected));
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(blame, msg(path, ": cannot open (", std::strerror(errno), ")", expected));
  std::stringstream ss;
  ss << in.rdbuf();
  if (in.bad()) fail(blame, msg(path, ": cannot read (", std::strerror(errno), ")", expected));
  return ss.str();
}

}  // namespace mg
