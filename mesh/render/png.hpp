#pragma once
// PNG output through stb_image_write: encoded in memory, then written through mg::AtomicFile
// (a crash never leaves a truncated PNG under the final name). stb's zlib is deterministic, so the
// same Image always gives the same bytes.
#include <string>

#include "mesh/render/render_image.hpp"

namespace mg::mesh {

// The PNG file's bytes (8-bit RGB).
std::string encode_png(const Image& img);

// Writes img to path; throws mg::Error naming path if it cannot be written.
void write_png(const std::string& path, const Image& img);

}  // namespace mg::mesh
