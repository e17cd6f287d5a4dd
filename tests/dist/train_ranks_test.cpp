// `meshgrad train` under `mpirun -np 2` against one process (docs/scale-out.md): the same
// optimisation, replicas identical after every step, bit-identical repeats, the sharded optimiser,
// and a job that stops as a whole, naming the rank, when one rank dies or fails.
#include <doctest/doctest.h>

#include <csignal>
#include <thread>

#include "tests/dist/dist_fixture.hpp"

using namespace mg::test::dist;

namespace {

const std::vector<std::string> kStages = {"id", "exp", "fusion", "e2e"};

// 5 epochs of 2 steps a stage (10 steps each), batches of 3 split 2 + 1 over two ranks.
const std::string& ten_steps() {
  static const std::string c = steps_config(5, 3);
  return c;
}

// The uninterrupted 2-rank run of ten_steps(), trained once per test binary.
const std::string& two_rank_run() {
  static const std::string run = [] {
    const std::string out = root() + "/ranks2";
    Run r = run_program(launch(2, train_args(tiny_prep(), ten_steps(), out, false)), "ranks2");
    REQUIRE_MESSAGE(r.code == 0, r.err);
    return out;
  }();
  return run;
}

double relative(double a, double b) { return std::abs(a - b) / std::max(std::abs(a), 1e-300); }

}  // namespace

TEST_CASE("dist: GradSync on 2 and 3 ranks gives the bits of a rank-order sum, and sharded Adam those of the whole") {
  for (int np : {2, 3}) {
    CAPTURE(np);
    std::vector<std::string> all = mpirun(np);
    all.push_back(MESHGRAD_GRAD_SYNC_RANKS);
    Run r = run_program(all, "grad-sync-" + std::to_string(np));
    CHECK_MESSAGE(r.code == 0, r.err);
    CHECK_MESSAGE(r.err.find("identical to the reference") != std::string::npos, r.err);
  }
}

TEST_CASE(
    "dist: 2 ranks train every stage as one process does, 10 steps a stage, replicas identical after every step") {
  const std::string one = root() + "/ranks1";
  Run r = run_program(launch(0, train_args(tiny_prep(), ten_steps(), one, false)), "ranks1");
  REQUIRE_MESSAGE(r.code == 0, r.err);
  // --check-replicas: after every step each rank's parameter arena is hashed and compared with
  // rank 0's; a difference stops the job.
  const std::string two = root() + "/ranks2-checked";
  std::vector<std::string> args = train_args(tiny_prep(), ten_steps(), two, false);
  args.push_back("--check-replicas");
  r = run_program(launch(2, args), "ranks2-checked");
  REQUIRE_MESSAGE(r.code == 0, r.err);
  for (const std::string& stage : kStages) {
    CAPTURE(stage);
    const auto a = log_records(one, stage), b = log_records(two, stage);
    REQUIRE(a.size() == 5);
    REQUIRE(b.size() == a.size());
    CHECK(b.back()["steps"] == a.back()["steps"]);
    CHECK(a.back()["steps"].get<int>() % 10 == 0);
    for (size_t e = 0; e < a.size(); ++e) {
      CAPTURE(e);
      for (auto& [term, v] : a[e]["train"].items())
        CHECK(relative(v.get<double>(), b[e]["train"][term].get<double>()) < 1e-5);
      CHECK(relative(a[e]["val"]["objective"].get<double>(), b[e]["val"]["objective"].get<double>()) < 1e-5);
    }
    // The parameters and Adam's state after the stage's 10 steps.
    const std::string last = "/" + stage + "/last.safetensors";
    const double d = relative_difference(one + last, two + last);
    MESSAGE(stage << ": 1 process vs 2 ranks, relative difference " << d);
    CHECK(d < 1e-5);
  }
  // Three ranks with a sharded optimiser: batches of 3 and 1 split 1 + 1 + 1 and 1 + 0 + 0 (two
  // ranks without a sample in the second step), the arena in three shards.
  const std::string three = root() + "/ranks3-sharded";
  args = train_args(tiny_prep(), ten_steps(), three, false);
  args.insert(args.end(), {"--shard-optimizer", "--check-replicas"});
  r = run_program(launch(3, args), "ranks3-sharded");
  REQUIRE_MESSAGE(r.code == 0, r.err);
  for (const std::string& stage : kStages) {
    const double d =
        relative_difference(one + "/" + stage + "/last.safetensors", three + "/" + stage + "/last.safetensors");
    MESSAGE(stage << ": 1 process vs 3 ranks (sharded), relative difference " << d);
    CHECK(d < 1e-5);
  }
  // The run folder is rank 0's alone, written as one process writes it.
  CHECK(not_whole(two).empty());
  CHECK(nlohmann::json::parse(file_bytes(two + "/run.json"))["ranks"] == 2);
}

TEST_CASE("dist: two 2-rank runs are bit-identical, and a sharded optimiser gives the same checkpoints") {
  const std::string again = root() + "/ranks2-again", sharded = root() + "/ranks2-sharded";
  Run r = run_program(launch(2, train_args(tiny_prep(), ten_steps(), again, false)), "ranks2-again");
  REQUIRE_MESSAGE(r.code == 0, r.err);
  std::vector<std::string> args = train_args(tiny_prep(), ten_steps(), sharded, false);
  args.push_back("--shard-optimizer");
  r = run_program(launch(2, args), "ranks2-sharded");
  REQUIRE_MESSAGE(r.code == 0, r.err);
  for (const std::string& stage : kStages)
    for (const char* f : {"/last.safetensors", "/best.safetensors"}) {
      const std::string path = "/" + stage + f;
      CAPTURE(path);
      CHECK(file_bytes(two_rank_run() + path) == file_bytes(again + path));
      // Each rank updates its half of the arena with the same arithmetic, and rank 0 gathers m and
      // v before it writes: the checkpoint is the whole state, the same bytes.
      CHECK(relative_difference(two_rank_run() + path, sharded + path) < 1e-5);
      CHECK(file_bytes(two_rank_run() + path) == file_bytes(sharded + path));
    }
  CHECK(file_bytes(two_rank_run() + "/final.safetensors") == file_bytes(again + "/final.safetensors"));
}

TEST_CASE(
    "dist: a rank killed with SIGKILL ends the job within seconds naming it, and --resume on 2 ranks or 1 finishes the run") {
  // A long e2e stage gives the kill a wide window: it lands once e2e has written a checkpoint.
  const std::string cfg = steps_config(2, 3, 60), ref = root() + "/kill-ref";
  Run r = run_program(launch(2, train_args(tiny_prep(), cfg, ref, false)), "kill-ref");
  REQUIRE_MESSAGE(r.code == 0, r.err);
  for (int resume_ranks : {2, 0}) {
    CAPTURE(resume_ranks);
    const std::string run = root() + "/killed-" + std::to_string(resume_ranks);
    const pid_t launcher = spawn_program(launch(2, train_args(tiny_prep(), cfg, run, false)), run + ".log");
    const auto t0 = std::chrono::steady_clock::now();
    while (!fs::exists(run + "/e2e/last.safetensors") &&
           std::chrono::steady_clock::now() - t0 < std::chrono::seconds(120))
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    const pid_t victim = rank_pid(launcher, 1);
    REQUIRE(victim > 0);
    ::kill(victim, SIGKILL);
    const auto t_kill = std::chrono::steady_clock::now();
    const int code = wait_code(launcher);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_kill).count();
    const std::string log = file_bytes(run + ".log");
    MESSAGE("mpirun ended " << seconds << " s after the kill, exit code " << code);
    CHECK(code != 0);
    CHECK(seconds < 10);
    CHECK_MESSAGE(log.find("rank 1") != std::string::npos, log);
    CHECK_MESSAGE(log.find("signal 9") != std::string::npos, log);
    int temporaries = 0;
    CHECK(not_whole(run, &temporaries).empty());  // the last good checkpoint reads whole
    REQUIRE(!fs::exists(run + "/final.safetensors"));
    r = run_program(launch(resume_ranks, train_args(tiny_prep(), cfg, run, true)), "resumed");
    REQUIRE_MESSAGE(r.code == 0, r.err);
    if (resume_ranks == 2)  // the same rank count: the run an uninterrupted one is
      CHECK(file_bytes(run + "/final.safetensors") == file_bytes(ref + "/final.safetensors"));
    else {
      // final.safetensors holds the parameters alone.
      const double d = relative_difference(ref + "/final.safetensors", run + "/final.safetensors");
      MESSAGE("resumed on 1 process: relative difference to the uninterrupted 2-rank run " << d);
      CHECK(d < 1e-5);
    }
  }
}

TEST_CASE("dist: a NaN that one rank meets stops every rank, rank 0 naming the rank, the step and the tensor") {
  const std::string data = root() + "/prep-nan", run = root() + "/nan-run";
  fs::remove_all(data);
  fs::copy(tiny_prep(), data, fs::copy_options::recursive);
  const std::string cfg = steps_config(1, 3);
  Run r = run_program(launch(2, train_args(data, cfg, run, false)), "nan-clean");
  REQUIRE_MESSAGE(r.code == 0, r.err);
  const std::string last = run + "/id/last.safetensors", before = file_bytes(last);
  // One training mesh gets a NaN feature: exactly one rank meets it in its part of a batch.
  auto dr = mg::read_npy<float>(data + "/dr.npy");
  dr.data[4] = std::numeric_limits<float>::quiet_NaN();
  mg::write_npy(data + "/dr.npy", dr);
  r = run_program(launch(2, train_args(data, steps_config(2, 3), run, true)), "nan-stop");
  CHECK(r.code == 1);
  CHECK_MESSAGE(r.err.find("non-finite L_") != std::string::npos, r.err);
  CHECK_MESSAGE(r.err.find("(on rank ") != std::string::npos, r.err);
  CHECK_MESSAGE(r.err.find("stage id: ") != std::string::npos, r.err);
  CHECK_MESSAGE(r.err.find(" from input tensor G") != std::string::npos, r.err);
  CHECK_MESSAGE(r.err.find("is kept") != std::string::npos, r.err);
  size_t reports = 0;
  for (size_t at = r.err.find("error: "); at != std::string::npos; at = r.err.find("error: ", at + 1)) ++reports;
  CHECK(reports == 1);  // agreed on by both ranks, reported once
  CHECK(file_bytes(last) == before);
}

TEST_CASE("dist: a file missing on one rank, or another config on it, stops the job naming the rank") {
  const std::string cfg = steps_config(1, 3), run = root() + "/missing-run", missing = root() + "/no-such-prep";
  // mpirun's MPMD form: rank 0 gets the data, rank 1 a PREP path that does not exist.
  std::vector<std::string> all = mpirun(1);
  const std::vector<std::string> good = train_args(tiny_prep(), cfg, run, false),
                                 bad = train_args(missing, cfg, run, false);
  all.push_back(MESHGRAD_CLI);
  all.insert(all.end(), good.begin(), good.end());
  all.insert(all.end(), {":", "-np", "1", MESHGRAD_CLI});
  all.insert(all.end(), bad.begin(), bad.end());
  const auto t0 = std::chrono::steady_clock::now();
  Run r = run_program(all, "missing");
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  CHECK(r.code != 0);
  CHECK(seconds < 30);
  CHECK_MESSAGE(r.err.find("error: rank 1 of 2: ") != std::string::npos, r.err);
  CHECK_MESSAGE(r.err.find(missing) != std::string::npos, r.err);

  // Another seed on rank 1: the ranks would train different models. Refused before any step.
  all = mpirun(1);
  std::vector<std::string> seeded = good;
  seeded.insert(seeded.end(), {"--seed", "77"});
  all.push_back(MESHGRAD_CLI);
  all.insert(all.end(), good.begin(), good.end());
  all.insert(all.end(), {":", "-np", "1", MESHGRAD_CLI});
  all.insert(all.end(), seeded.begin(), seeded.end());
  fs::remove_all(run);
  r = run_program(all, "seeded");
  CHECK(r.code == 1);
  CHECK_MESSAGE(r.err.find("rank 1 of 2 has another configuration than rank 0") != std::string::npos, r.err);
  CHECK(!fs::exists(run + "/id"));
}

TEST_CASE("dist: a command other than train under mpirun is refused with exit 2, before it writes anything") {
  const std::string out = root() + "/synth-under-mpirun";
  Run r = run_program(launch(2, {"synth", "--out", out, "--identities", "2", "--expressions", "1", "--quiet"}),
                      "synth-mpirun");
  CHECK(r.code == 2);
  CHECK_MESSAGE(r.err.find("meshgrad synth runs as one process: mpirun started 2") != std::string::npos, r.err);
  CHECK(!fs::exists(out));
}
