// A damaged RUN/<stage>/log.jsonl met by train --resume: refused with exit 1, naming the log and
// the line, and the damaged line quoted as text (control and non-UTF-8 bytes escaped), whatever it holds.
#include <doctest/doctest.h>

#include <fstream>
#include <string>

#include "tests/cli/fault_fixture.hpp"
#include "tests/message_text.hpp"

using namespace mg::test::fault;

TEST_CASE("run log: a damaged log.jsonl on --resume is refused by name and quoted as text") {
  const std::string run = root() + "/run-bad-log", cfg = smoke_config(1);
  Run one = cli(train_args(tiny_prep(), cfg, run, false));
  REQUIRE_MESSAGE(one.code == 0, one.err);
  const std::string lines[] = {std::string("\x1b[2J\xff\xfe garbage\x07", 14), "{\"epoch\": \"zero\"}", "[1, 2]"};
  for (const std::string& line : lines) {
    std::ofstream(run + "/id/log.jsonl", std::ios::binary) << line << "\n";
    Run r = cli(train_args(tiny_prep(), smoke_config(2), run, true));
    CHECK(r.code == 1);
    CHECK_MESSAGE(
        r.err.find(run + "/id/log.jsonl: line 1 is not a log record (expected a JSON object") != std::string::npos,
        r.err);
    CHECK_MESSAGE(mg::test::is_message_text(r.err), r.err);
  }
}
