#pragma once
// The git revision (12 hex digits, or "unknown" outside a git checkout) this build was made from:
// what checkpoints record and `meshgrad --version` prints. Defined in a source generated at build
// time (cmake/WriteRevision.cmake), so that a commit recompiles that one file, not every file that
// includes checkpoint.hpp.
namespace mg {
const char* build_revision();
}
