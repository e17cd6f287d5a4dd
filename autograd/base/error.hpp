#pragma once
// The error types every layer throws. The CLI maps them to exit codes:
// UsageError -> 2 (the command line or a config is wrong), any other mg::Error -> 1.
#include <cstdio>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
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

// Bytes from a file or the command line as they may be quoted in a message: printable ASCII and
// well-formed UTF-8 stay, control bytes, DEL and bytes that are not well-formed UTF-8 become \xNN, a
// backslash becomes \\; more than max_bytes input bytes are cut and end in "...". A message must stay
// readable text whatever garbage the file held (a terminal, a log, a JSON report).
inline std::string printable(std::string_view s, size_t max_bytes = 80) {
  std::string out;
  const size_t n = s.size() < max_bytes ? s.size() : max_bytes;
  auto byte = [&](size_t i) { return static_cast<unsigned char>(s[i]); };
  auto cont = [&](size_t i) { return i < n && (byte(i) & 0xC0) == 0x80; };
  for (size_t i = 0; i < n;) {
    const unsigned char c = byte(i);
    // UTF-8 sequence length, rejecting overlong forms, surrogates and code points above U+10FFFF.
    size_t len = c >= 0xC2 && c <= 0xDF ? 2 : c >= 0xE0 && c <= 0xEF ? 3 : c >= 0xF0 && c <= 0xF4 ? 4 : 1;
    if (len > 1) {
      bool ok = cont(i + 1) && (len < 3 || cont(i + 2)) && (len < 4 || cont(i + 3));
      if (ok && c == 0xE0) ok = byte(i + 1) >= 0xA0;
      if (ok && c == 0xED) ok = byte(i + 1) < 0xA0;
      if (ok && c == 0xF0) ok = byte(i + 1) >= 0x90;
      if (ok && c == 0xF4) ok = byte(i + 1) < 0x90;
      if (ok && c == 0xC2) ok = byte(i + 1) >= 0xA0;  // U+0080..U+009F are C1 control characters
      if (ok) {
        out.append(s.data() + i, len);
        i += len;
        continue;
      }
    }
    if (c == '\\') {
      out += "\\\\";
    } else if (c >= 32 && c < 127) {
      out += char(c);
    } else {
      char b[8];
      std::snprintf(b, sizeof b, "\\x%02x", c);
      out += b;
    }
    ++i;
  }
  return s.size() > n ? out + "..." : out;
}

}  // namespace mg
