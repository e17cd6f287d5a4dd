// mg::printable: the one way user bytes are quoted in error messages (autograd/base/error.hpp).
#include <doctest/doctest.h>

#include <string>

#include "autograd/base/error.hpp"

TEST_CASE("printable: plain text and well-formed UTF-8 pass unchanged") {
  CHECK(mg::printable("model.hidden") == "model.hidden");
  CHECK(mg::printable("Gesicht_\xc3\xa4\xe2\x82\xac\xf0\x9f\x98\x80") ==
        "Gesicht_\xc3\xa4\xe2\x82\xac\xf0\x9f\x98\x80");
}

TEST_CASE("printable: control bytes and DEL and backslash and malformed UTF-8 are escaped") {
  CHECK(mg::printable(std::string("a\0b\n\x7f", 5)) == "a\\x00b\\x0a\\x7f");
  CHECK(mg::printable("C:\\x") == "C:\\\\x");                 // so a literal "\x41" cannot pass for an escaped byte
  CHECK(mg::printable("\xed") == "\\xed");                    // lone lead byte (the garbage.json finding)
  CHECK(mg::printable("\xc3(") == "\\xc3(");                  // lead byte without continuation
  CHECK(mg::printable("\x80\xbf") == "\\x80\\xbf");           // stray continuation bytes
  CHECK(mg::printable("\xc0\xaf") == "\\xc0\\xaf");           // overlong '/'
  CHECK(mg::printable("\xe0\x80\xaf") == "\\xe0\\x80\\xaf");  // overlong 3-byte form
  CHECK(mg::printable("\xed\xa0\x80") == "\\xed\\xa0\\x80");  // UTF-16 surrogate U+D800
  CHECK(mg::printable("\xf4\x90\x80\x80") == "\\xf4\\x90\\x80\\x80");  // above U+10FFFF
  CHECK(mg::printable("\xc2\x85") == "\\xc2\\x85");                    // C1 control NEL
  CHECK(mg::printable("\xff\xfe") == "\\xff\\xfe");
}

TEST_CASE("printable: long input is cut at max_bytes and marked") {
  const std::string s(200, 'a');
  CHECK(mg::printable(s) == std::string(80, 'a') + "...");
  CHECK(mg::printable(s, 3) == "aaa...");
  CHECK(mg::printable("abc", 3) == "abc");
  // A sequence cut in the middle is escaped, never emitted half.
  CHECK(mg::printable("ab\xe2\x82\xac", 3) == "ab\\xe2...");
}
