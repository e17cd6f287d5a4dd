#pragma once
// Helpers shared by the data tests: scratch folders, small synthetic meshes, file hashes.
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>
#include <vector>

#include "ict_dir.hpp"
#include "mesh/io.hpp"
#include "mesh/types.hpp"

namespace mg::test {

namespace fs = std::filesystem;

// A fresh, empty folder under the build tree, unique per test process.
inline std::string scratch_dir(const std::string& name) {
  fs::path p = fs::temp_directory_path() / ("meshgrad-data-" + std::to_string(::getpid())) / name;
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

// An n × n vertex grid in the xy-plane (spacing 1 mm), triangulated, CCW seen from +z, bent by
// (a, b, c) so that different identities/expressions give different, smooth shapes.
inline mesh::Mesh grid_mesh(int n, double a = 0, double b = 0, double c = 0) {
  mesh::Mesh m;
  m.V.resize(n * n, 3);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      double u = double(x) / (n - 1) - 0.5, v = double(y) / (n - 1) - 0.5;
      m.V.row(y * n + x) << x * (1 + 0.1 * c), y, 2.0 * a * u * u + 1.5 * b * v * v + 0.5 * c * u * v;
    }
  m.F.resize(2 * (n - 1) * (n - 1), 3);
  int f = 0;
  for (int y = 0; y + 1 < n; ++y)
    for (int x = 0; x + 1 < n; ++x) {
      int i = y * n + x;
      m.F.row(f++) << i, i + 1, i + n + 1;
      m.F.row(f++) << i, i + n + 1, i + n;
    }
  return m;
}

// FNV-1a over the relative paths and bytes of every file under root, in sorted path order.
inline uint64_t hash_tree(const std::string& root) {
  std::vector<std::string> files;
  for (auto& e : fs::recursive_directory_iterator(root))
    if (e.is_regular_file()) files.push_back(fs::relative(e.path(), root).string());
  std::sort(files.begin(), files.end());
  uint64_t h = 1469598103934665603ull;
  auto feed = [&](const char* p, size_t n) {
    for (size_t i = 0; i < n; ++i) h = (h ^ (unsigned char)p[i]) * 1099511628211ull;
  };
  for (auto& f : files) {
    feed(f.data(), f.size() + 1);
    std::ifstream in(fs::path(root) / f, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    feed(bytes.data(), bytes.size());
  }
  return h;
}

inline void write_text(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path) << text;
}

// Writes ROOT/Tester_i/Blendshape/shape_j.obj for a small grid-mesh fwh dataset.
inline void write_grid_fwh(const std::string& root, int identities, int expressions, int n = 7) {
  for (int i = 0; i < identities; ++i)
    for (int j = 0; j < expressions; ++j) {
      std::string dir = root + "/Tester_" + std::to_string(i + 1) + "/Blendshape";
      fs::create_directories(dir);
      mesh::write_mesh(dir + "/shape_" + std::to_string(j) + ".obj", grid_mesh(n, 0.3 * i, 0.2 * j, 0.05 * (i + j)));
    }
}

}  // namespace mg::test
