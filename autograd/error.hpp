#pragma once
// The error types every layer throws. The CLI maps them to exit codes:
// UsageError -> 2 (the command line or a config is wrong), any other mg::Error -> 1.
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace mg {

struct Error : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Wrong arguments, an unknown config key, a value of the wrong type: the user must change the call.
struct UsageError : Error {
  using Error::Error;
};

// Builds a message from pieces: throw Error(msg("file ", path, ": line ", n, ": expected ", what));
template <typename... Parts>
std::string msg(Parts&&... parts) {
  std::ostringstream s;
  (s << ... << std::forward<Parts>(parts));
  return s.str();
}

}  // namespace mg
