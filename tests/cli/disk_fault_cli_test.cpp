// Disk faults injected through the one write path (mg::AtomicFile's test-only hook,
// MESHGRAD_FAIL_WRITE_AFTER=<bytes>:<path text>: ENOSPC after that many bytes): for every kind of
// output of train, prepare and eval, the command ends with exit 1 and a message naming the file and
// the system error, no half-written file is left, every earlier output stays whole (byte-identical
// where it existed before), and a rerun or --resume afterwards gives the uninterrupted result.
#include <doctest/doctest.h>

#include <map>
#include <string>
#include <vector>

#include "tests/cli/fault_fixture.hpp"

using namespace mg::test::fault;

namespace {

const std::string kNoSpace = ": write failed (No space left on device)";

std::string fail_after(uint64_t bytes, const std::string& file) {
  return "MESHGRAD_FAIL_WRITE_AFTER=" + std::to_string(bytes) + ":" + file;
}

struct Fault {
  std::string file;  // path text the hook matches
  uint64_t bytes;    // bytes allowed before ENOSPC
};

}  // namespace

TEST_CASE("disk faults: a failed train write of any output exits 1 naming the file and leaves every output whole") {
  const std::string cfg = smoke_config(2), ref = reference_final();
  // Budgets: 0 fails the first write of the file; a size past the first write fails the second
  // one (last.safetensors is 2.7 MB, a log line about 310 bytes in this run), so the earlier
  // version exists when the write fails.
  const std::vector<Fault> faults = {{"/config.json", 0},
                                     {"/config.json", 100},
                                     {"/reference.obj", 0},
                                     {"/reference.obj", 1000},
                                     {"/norm_min.npy", 0},
                                     {"/norm_max.npy", 200},
                                     {"/run.json", 0},
                                     {"id/log.jsonl", 0},
                                     {"id/log.jsonl", 400},
                                     {"fusion/log.jsonl", 0},
                                     {"id/last.safetensors", 0},
                                     {"id/last.safetensors", 1000},
                                     {"id/last.safetensors", 3000000},
                                     {"exp/last.safetensors", 3000000},
                                     {"id/best.safetensors", 0},
                                     {"e2e/last.safetensors", 3000000},
                                     {"/final.safetensors", 0},
                                     {"/final.safetensors", 1000}};
  int injected = 0, survived = 0;
  for (size_t k = 0; k < faults.size(); ++k) {
    const Fault& f = faults[k];
    CAPTURE(f.file);
    CAPTURE(f.bytes);
    const std::string run = root() + "/run-fault-" + std::to_string(k);
    Run r = cli(train_args(tiny_prep(), cfg, run, false), {fail_after(f.bytes, f.file)});
    CHECK(r.code == 1);
    CHECK_MESSAGE(r.err.find(f.file + kNoSpace) != std::string::npos, r.err);
    CHECK_MESSAGE(r.err.find(run) != std::string::npos, r.err);
    CHECK(not_whole(run) == "");
    injected += r.code == 1;
    // Every checkpoint left behind loads, and --resume finishes the run bit-identically.
    Run resumed = cli(train_args(tiny_prep(), cfg, run, true));
    CHECK_MESSAGE(resumed.code == 0, resumed.err);
    const bool same = file_bytes(run + "/final.safetensors") == ref;
    CHECK(same);
    survived += r.code == 1 && resumed.code == 0 && same;
    fs::remove_all(run);
  }
  MESSAGE("train: " << injected << " write faults injected, " << survived << " resumed to the uninterrupted result");
}

TEST_CASE("disk faults: a failed checkpoint write on --resume keeps the previous checkpoint byte-identical") {
  const std::string run = root() + "/run-fault-resume";
  Run one = cli(train_args(tiny_prep(), smoke_config(1), run, false));
  REQUIRE_MESSAGE(one.code == 0, one.err);
  const auto before = snapshot(run);
  for (const Fault& f :
       std::vector<Fault>{{"id/last.safetensors", 0}, {"id/last.safetensors", 100000}, {"id/log.jsonl", 10}}) {
    CAPTURE(f.file);
    const std::string previous = file_bytes(run + "/" + f.file);
    Run r = cli(train_args(tiny_prep(), smoke_config(2), run, true), {fail_after(f.bytes, f.file)});
    CHECK(r.code == 1);
    CHECK_MESSAGE(r.err.find(run + "/" + f.file + kNoSpace) != std::string::npos, r.err);
    CHECK(not_whole(run) == "");
    CHECK(file_bytes(run + "/" + f.file) == previous);  // the failed write left the old file as it was
  }
  CHECK(file_bytes(run + "/id/last.safetensors") == before.at("id/last.safetensors"));  // still epoch 1
  // The later stages and final were never reached: as before, byte for byte.
  for (auto& [name, bytes] : before)
    if (name.rfind("id/", 0) != 0 && name.find('/') != std::string::npos)
      CHECK_MESSAGE(file_bytes(run + "/" + name) == bytes, name);
  CHECK(file_bytes(run + "/final.safetensors") == before.at("final.safetensors"));
  Run resumed = cli(train_args(tiny_prep(), smoke_config(2), run, true));
  REQUIRE_MESSAGE(resumed.code == 0, resumed.err);
  CHECK(file_bytes(run + "/final.safetensors") == resumed_reference_final());
}

TEST_CASE("disk faults: a failed PREP write leaves no PREP that train accepts, and an earlier PREP untouched") {
  const std::string prep = root() + "/prep-fault", cfg = smoke_config(1);
  int injected = 0;
  for (const Fault& f :
       std::vector<Fault>{{"/dr.npy", 0}, {"/meshes.npy", 1000}, {"/manifest.json", 0}, {"/faces.npy", 64}}) {
    CAPTURE(f.file);
    Run r = cli(prepare_args(prep), {fail_after(f.bytes, f.file)});
    CHECK(r.code == 1);
    CHECK_MESSAGE(r.err.find(f.file + kNoSpace) != std::string::npos, r.err);
    CHECK(!fs::exists(prep));
    for (auto& e : fs::directory_iterator(root()))  // the staging folder went with the failure
      CHECK_MESSAGE(e.path().filename().string().rfind("prep-fault", 0) != 0, e.path());
    Run t = cli(train_args(prep, cfg, root() + "/run-on-failed-prep", false));
    CHECK(t.code == 1);
    CHECK_MESSAGE(t.err.find(prep + "/manifest.json: cannot open") != std::string::npos, t.err);
    injected += r.code == 1;
  }
  // A prepare over an existing PREP that fails keeps the old one, byte for byte.
  Run good = cli(prepare_args(prep));
  REQUIRE_MESSAGE(good.code == 0, good.err);
  const auto before = snapshot(prep);
  for (const Fault& f : std::vector<Fault>{{"/dr_aug.npy", 0}, {"/manifest.json", 10}}) {
    CAPTURE(f.file);
    Run r = cli(prepare_args(prep), {fail_after(f.bytes, f.file)});
    CHECK(r.code == 1);
    CHECK_MESSAGE(r.err.find(f.file + kNoSpace) != std::string::npos, r.err);
    CHECK(snapshot(prep) == before);
    injected += r.code == 1;
  }
  Run t = cli(train_args(prep, cfg, root() + "/run-on-kept-prep", false));
  CHECK_MESSAGE(t.code == 0, t.err);
  MESSAGE("prepare: " << injected << " write faults injected");
}

TEST_CASE("disk faults: a failed report write keeps the earlier report files intact") {
  const std::string run = root() + "/run-report", out = root() + "/report";
  Run t = cli(train_args(tiny_prep(), smoke_config(1), run, false));
  REQUIRE_MESSAGE(t.code == 0, t.err);
  Run e = cli({"eval", "--run", run, "--out", out, "--quiet"});
  REQUIRE_MESSAGE(e.code == 0, e.err);
  const auto before = snapshot(out);
  REQUIRE(before.count("report.md"));
  REQUIRE(before.count("metrics.json"));
  int injected = 0;
  for (const Fault& f : std::vector<Fault>{{"/report.md", 0}, {"/metrics.json", 100}, {".png", 500}}) {
    CAPTURE(f.file);
    Run r = cli({"eval", "--run", run, "--out", out, "--quiet"}, {fail_after(f.bytes, f.file)});
    CHECK(r.code == 1);
    CHECK_MESSAGE(r.err.find(out + "/") != std::string::npos, r.err);
    CHECK_MESSAGE(r.err.find(kNoSpace) != std::string::npos, r.err);
    // eval is deterministic: whatever it rewrote before the fault has the same bytes.
    CHECK(snapshot(out) == before);
    CHECK(not_whole(out) == "");
    injected += r.code == 1;
  }
  MESSAGE("eval: " << injected << " write faults injected");
}

TEST_CASE("disk faults: a malformed MESHGRAD_FAIL_WRITE_AFTER is an error, not a silently disabled hook") {
  Run r = cli(train_args(tiny_prep(), smoke_config(1), root() + "/run-bad-hook", false),
              {"MESHGRAD_FAIL_WRITE_AFTER=12x:log"});
  CHECK(r.code == 1);
  CHECK_MESSAGE(
      r.err.find("MESHGRAD_FAIL_WRITE_AFTER: expected <bytes>[:<path text>], got '12x:log'") != std::string::npos,
      r.err);
}
