// meshgrad: one binary, one subcommand per file in this folder (each registers itself).
// Exit codes: 0 ok, 1 runtime error, 2 usage error.
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>

#include "autograd/base/error.hpp"
#include "autograd/base/build_revision.hpp"
#include "layers/dist/comm.hpp"
#include "models/cli/args.hpp"

namespace {

void print_usage(FILE* out) {
  std::fprintf(out, "meshgrad %s — graph networks on meshes (DR disentangling of 3D faces)\n\n", MESHGRAD_VERSION);
  std::fprintf(out, "usage: meshgrad <command> [options]   (meshgrad <command> --help for its options)\n\ncommands:\n");
  auto cmds = mg::cli::commands();
  std::sort(cmds.begin(), cmds.end(), [](auto a, auto b) { return std::strcmp(a->name, b->name) < 0; });
  for (auto* c : cmds) std::fprintf(out, "  %-12s %s\n", c->name, c->summary);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    print_usage(stderr);
    return 2;
  }
  std::string name = argv[1];
  if (name == "--help" || name == "-h" || name == "help") {
    print_usage(stdout);
    return 0;
  }
  if (name == "--version") {
    std::printf("meshgrad %s (%s)\n", MESHGRAD_VERSION, mg::build_revision());
    return 0;
  }
  for (auto* c : mg::cli::commands()) {
    if (name != c->name) continue;
    auto& world = mg::nn::dist::Comm::world();
    // Only training runs as several ranks; any other command started N times by mpirun would
    // write the same outputs N times over.
    const auto launch = mg::nn::dist::launch_from_env();
    if (launch.size > 1 && name != "train") {
      if (launch.rank == 0)
        std::fprintf(stderr,
                     "error: meshgrad %s runs as one process: mpirun started %d; only train runs data-parallel\n",
                     name.c_str(), launch.size);
      return 2;
    }
    int code = 0;
    try {
      code = c->fn(argc - 1, argv + 1);
    } catch (const mg::nn::dist::AgreedError& e) {
      // Every rank reached it together: rank 0 reports it, all exit cleanly.
      if (world.rank() == 0) std::fprintf(stderr, "error: %s\n", e.what());
      code = 1;
    } catch (const std::exception& e) {
      code = dynamic_cast<const mg::UsageError*>(&e) ? 2 : 1;
      if (!world.distributed()) {
        std::fprintf(stderr, "error: %s\n", e.what());
        return code;
      }
      // One rank's own error: the others may be waiting for it in a collective, so it ends the
      // whole job (MPI_Abort) after saying which rank it was.
      std::fprintf(stderr, "error: rank %d of %d: %s\n", world.rank(), world.size(), e.what());
      std::fflush(stderr);
      world.abort(code);
    }
    mg::nn::dist::Comm::finalize();
    return code;
  }
  std::fprintf(stderr, "meshgrad: unknown command '%s'\n\n", mg::printable(name).c_str());
  print_usage(stderr);
  return 2;
}
