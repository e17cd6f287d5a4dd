// meshgrad dr encode|decode: one mesh to its deformation representation (the paper's §3.1, docs/dr.md) and back.
#include <cstdio>
#include <string>

#include "autograd/base/error.hpp"
#include "autograd/base/npy.hpp"
#include "mesh/dr_decode.hpp"
#include "mesh/dr_encode.hpp"
#include "mesh/io.hpp"
#include "mesh/topology.hpp"
#include "models/cli/args.hpp"

// A namespace of its own: the CLI is compiled as one unity file (models/CMakeLists.txt).
namespace cmd_dr {
namespace {

const char* kUsage =
    "usage: meshgrad dr encode --ref R.obj --mesh M.obj --out M.npy [--no-normal-term]\n"
    "       meshgrad dr decode --ref R.obj --dr M.npy --out M2.obj [--iterations N] [--no-normal-term]\n"
    "\n"
    "encode: the DR of M relative to the reference R (same topology), a V x 9 float64 .npy:\n"
    "        [S00-1, S01, S02, S11-1, S12, S22-1, theta*wx, theta*wy, theta*wz] per vertex.\n"
    "decode: the mesh (R's faces) whose DR is the given V x 9 array, centroid at R's centroid.\n"
    "        --iterations N: refinement steps after the least-squares solve (default 2, 0..100;\n"
    "        0 is the solve alone, docs/dr.md). Each step re-encodes the mesh and solves for the\n"
    "        difference; on the ICT face, 2 steps bring decode(encode(M)) within 1e-4 x diameter.\n"
    "Meshes: .obj, .off or .ply. --no-normal-term drops the normal term (docs/dr.md; both sides must agree).\n";

int run(int argc, char** argv) {
  const std::string sub = mg::cli::Args::subcommand(argc, argv, {"encode", "decode"}, kUsage);
  if (sub.empty()) return 0;
  mg::cli::Args a(argc - 1, argv + 1, kUsage, "dr " + sub);
  if (a.help()) return 0;
  std::string ref_path = a.required("--ref");
  std::string in_path = a.required(sub == "encode" ? "--mesh" : "--dr");
  std::string out_path = a.required("--out");
  mg::mesh::DrOptions opt;
  opt.normal_term = !a.flag("--no-normal-term");
  mg::mesh::DecodeOptions dec;
  if (sub == "decode") dec.iterations = a.get_int32("--iterations", dec.iterations, 0, 100);
  a.finish();

  mg::mesh::Mesh ref = mg::mesh::read_mesh(ref_path);
  mg::mesh::DrReference dr = mg::mesh::make_dr_reference(ref.V, ref.F, opt);
  if (sub == "encode") {
    mg::mesh::Mesh m = mg::mesh::read_mesh(in_path);
    mg::mesh::require_same_topology(ref, ref_path, m, in_path);
    mg::mesh::Features f = mg::mesh::dr_encode(dr, m.V);
    mg::write_npy(out_path, {f.rows(), f.cols()}, f.data());
  } else {
    auto f = mg::read_npy<double>(in_path, {ref.V.rows(), mg::mesh::kDrDims});
    mg::mesh::Features feat = Eigen::Map<const mg::mesh::Features>(f.data.data(), ref.V.rows(), mg::mesh::kDrDims);
    mg::mesh::Mesh out;
    out.V = mg::mesh::DrDecoder(dr).decode(feat, dec);
    out.F = ref.F;
    mg::mesh::write_mesh(out_path, out);
  }
  return 0;
}

mg::cli::Command reg{"dr", "deformation representation: encode a mesh to V x 9 .npy, decode back", run};

}  // namespace
}  // namespace cmd_dr
