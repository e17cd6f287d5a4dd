// synth --layout coma (3 subjects × 3 sequences × 6 frames at 300 vertices) through the real CLI:
// prepare --layout coma reads it unchanged; frame 0 is the subject's neutral (synth's fwh shape_0),
// the middle frame the apex; the same seed gives the same bytes whatever the thread count; a root
// missing a sequence or with frames of another vertex count is refused, naming the path, with
// nothing left in --out.
#include <doctest/doctest.h>

#include <cstdlib>
#include <nlohmann/json.hpp>
#include <sys/wait.h>

#include "data_test_util.hpp"
#include "mesh/metrics.hpp"
#include "models/data/dataset_coma.hpp"
#include "models/data/synth.hpp"

using namespace mg;

// A namespace of its own: the data tests are one unity file, anonymous namespaces included.
namespace synth_coma_test {

constexpr int kSubjects = 3, kSequences = 3, kFrames = 6;

struct CliRun {
  int code;
  std::string err;
};

// `meshgrad ARGS` (one shell command line); its exit code and its stderr.
CliRun run_cli(const std::string& args) {
  const std::string err_file = test::scratch_dir("synth-coma-cli") + "/stderr";
  const int status = std::system((std::string(MESHGRAD_CLI) + " " + args + " >/dev/null 2>" + err_file).c_str());
  std::ifstream in(err_file);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1,
          std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>())};
}

std::string synth_args(const std::string& out) {
  return "synth --layout coma --out " + out + " --identities " + std::to_string(kSubjects) + " --expressions " +
         std::to_string(kSequences) + " --frames " + std::to_string(kFrames) +
         " --vertices 300 --seed 5 --threads 2 --quiet --model " + test::kIct;
}

// The CLI's output, made once for every test case here.
const std::string& coma_data() {
  static const std::string d = [] {
    REQUIRE_MESSAGE(test::fs::exists(MESHGRAD_CLI), "build meshgrad_cli first: " << MESHGRAD_CLI);
    const std::string out = test::scratch_dir("synth-coma") + "/d";
    const CliRun r = run_cli(synth_args(out));
    REQUIRE_MESSAGE(r.code == 0, r.err);
    return out;
  }();
  return d;
}

// Exit 1 with every one of `says` in the message, and neither PREP nor a PREP.tmp-<pid> left.
void check_refused(const std::string& root, const std::vector<std::string>& says) {
  const test::fs::path p(root);
  const std::string prep = p.parent_path().string() + "/prep-of-" + p.filename().string();
  const CliRun r = run_cli("prepare --data " + root + " --layout coma --out " + prep + " --quiet");
  CHECK(r.code == 1);
  for (auto& s : says) CHECK_MESSAGE(r.err.find(s) != std::string::npos, r.err);
  for (auto& e : test::fs::directory_iterator(p.parent_path()))
    CHECK_MESSAGE(e.path().filename().string().rfind("prep-of-", 0) != 0, "left behind: " << e.path());
}

}  // namespace synth_coma_test

TEST_CASE("synth coma: COMA's names, read by prepare --layout coma unchanged") {
  using namespace synth_coma_test;
  const std::string& d = coma_data();
  CHECK(test::fs::is_regular_file(d + "/FaceTalk_170725_00137_TA/bareteeth/bareteeth.000001.ply"));
  CHECK(test::fs::is_regular_file(d + "/FaceTalk_170731_00024_TA/eyebrow/eyebrow.000006.ply"));
  CHECK(test::fs::is_regular_file(d + "/meta.json"));
  const std::string prep = test::fs::path(d).parent_path().string() + "/prep";
  const CliRun r = run_cli("prepare --data " + d + " --layout coma --out " + prep + " --test-identities 1 --quiet");
  REQUIRE_MESSAGE(r.code == 0, r.err);
  std::ifstream in(prep + "/manifest.json");
  const auto manifest = nlohmann::json::parse(in);
  CHECK(manifest["counts"]["meshes"] == kSubjects * kSequences * kFrames);
  CHECK(manifest["counts"]["identities"] == kSubjects);
  CHECK(manifest["counts"]["expressions"] == kSequences);
  CHECK(manifest["expressions"] == std::vector<std::string>{"bareteeth", "cheeks_in", "eyebrow"});
}

TEST_CASE("synth coma: frame 0 is the subject's neutral, the middle frame the apex, the last the neutral again") {
  using namespace synth_coma_test;
  const std::string& d = coma_data();
  const auto coma = data::read_coma(d);
  REQUIRE(coma.items.size() == size_t(kSubjects * kSequences * kFrames));
  // The same seed's fwh neutrals are the subjects' identities.
  data::SynthOptions o;
  o.out = test::fs::path(d).parent_path().string() + "/fwh";
  o.model_dir = test::kIct;
  o.identities = kSubjects;
  o.expressions = 1;
  o.seed = 5;
  o.vertices = 300;
  o.quiet = true;
  data::synthesize(o);
  std::ifstream in(d + "/meta.json");
  const auto meta = nlohmann::json::parse(in);
  const int apex = kFrames / 2;
  CHECK(meta["sequence_curve"]["apex_frame"] == apex);
  for (int s = 0; s < kSubjects; ++s) {
    const mesh::Vertices neutral =
        mesh::read_mesh(o.out + "/Tester_" + std::to_string(s + 1) + "/Blendshape/shape_0.obj").V;
    for (int q = 0; q < kSequences; ++q) {
      CAPTURE(s);
      CAPTURE(q);
      const size_t first = size_t((s * kSequences + q) * kFrames);
      CHECK(coma.items[first].file.find(coma.expressions[size_t(q)] + ".000001.ply") != std::string::npos);
      // PLY stores float32: ~100 mm coordinates round to within 4e-6 mm.
      CHECK((coma.V[first] - neutral).cwiseAbs().maxCoeff() < 1e-5);
      CHECK((coma.V[first + kFrames - 1] - neutral).cwiseAbs().maxCoeff() < 1e-5);
      std::vector<double> moved;
      for (int t = 0; t < kFrames; ++t)
        moved.push_back(mesh::average_vertex_distance(coma.V[first + size_t(t)], neutral));
      MESSAGE("displacement per frame (mm): " << moved[1] << " " << moved[2] << " " << moved[3] << " " << moved[4]);
      for (int t = 1; t <= apex; ++t) CHECK(moved[size_t(t)] > moved[size_t(t - 1)]);
      for (int t = apex + 1; t < kFrames; ++t) CHECK(moved[size_t(t)] < moved[size_t(t - 1)]);
      CHECK(moved[size_t(apex)] > 0.1);
      const auto& row = meta["frames"][size_t(s * kSequences + q)];
      CHECK(row["intensity"][size_t(apex)] == row["performer_intensity"]);
    }
  }
}

TEST_CASE("synth coma: the same seed gives the same bytes with any thread count") {
  using namespace synth_coma_test;
  const std::string& d = coma_data();  // 2 threads, through the CLI
  data::SynthOptions o;
  o.layout = "coma";
  o.out = test::fs::path(d).parent_path().string() + "/again";
  o.model_dir = test::kIct;
  o.identities = kSubjects;
  o.expressions = kSequences;
  o.frames = kFrames;
  o.seed = 5;
  o.vertices = 300;
  o.threads = 1;
  o.quiet = true;
  const auto r = data::synthesize(o);
  CHECK(r.frames == kFrames);
  CHECK(test::hash_tree(o.out) == test::hash_tree(d));
}

TEST_CASE("synth coma: prepare refuses a subject missing a sequence and frames of another vertex count") {
  using namespace synth_coma_test;
  const std::string& d = coma_data();
  const std::string base = test::scratch_dir("synth-coma-bad");
  const std::string missing = base + "/missing", mixed = base + "/mixed";
  test::fs::copy(d, missing, test::fs::copy_options::recursive);
  test::fs::copy(d, mixed, test::fs::copy_options::recursive);
  test::fs::remove_all(missing + "/FaceTalk_170728_03272_TA/cheeks_in");
  check_refused(missing, {missing + "/FaceTalk_170728_03272_TA/cheeks_in: missing sequence"});
  const std::string odd = mixed + "/FaceTalk_170731_00024_TA/eyebrow/eyebrow.000004.ply";
  mesh::write_mesh(odd, test::grid_mesh(7));
  check_refused(mixed, {odd, "vertex count 300 vs 49"});
}
