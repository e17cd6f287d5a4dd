#include "mesh/ply_header.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <utility>
#include <vector>

#include "autograd/base/error.hpp"

namespace mg::mesh {

namespace {

struct PlyProperty {
  std::string name;
  int size = 0;        // scalar: bytes; list: bytes of one item
  int count_size = 0;  // list: bytes of the length field; 0 for a scalar
};
struct PlyElement {
  std::string name;
  long long count = 0;
  int line = 0;
  std::vector<PlyProperty> props;
};

int ply_type_size(const std::string& t) {
  static const std::pair<const char*, int> types[] = {{"char", 1},  {"uchar", 1},   {"int8", 1},   {"uint8", 1},
                                                      {"short", 2}, {"ushort", 2},  {"int16", 2},  {"uint16", 2},
                                                      {"int", 4},   {"uint", 4},    {"int32", 4},  {"uint32", 4},
                                                      {"float", 4}, {"float32", 4}, {"double", 8}, {"float64", 8}};
  for (auto& [name, size] : types)
    if (t == name) return size;
  return 0;
}

bool ply_name_ok(const std::string& s) {
  static const char* reserved[] = {"ply", "format", "comment", "obj_info", "element", "property", "list", "end_header"};
  for (const char* r : reserved)
    if (s == r) return false;
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.';
  });
}

}  // namespace

// Findings it answers (tests/mesh/io_regress_test.cpp): fuzz_mesh "!nd_header" and "end_header#"
// (OpenMesh never returns), oom-c5b6939b ("element vertex <garbage>4": OpenMesh grew its element
// list without bound).
PlyCounts check_ply_header(const std::string& path) {
  constexpr size_t kMaxHeader = 1 << 16;
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(msg(path, ": cannot open (", std::strerror(errno), ")"));
  in.seekg(0, std::ios::end);
  const long long file_bytes = (long long)in.tellg();
  in.seekg(0);
  std::string head(size_t(std::min<long long>(file_bytes, kMaxHeader)), '\0');
  in.read(&head[0], std::streamsize(head.size()));
  if (head.compare(0, 3, "ply") != 0 || (head.size() > 3 && head[3] != '\n' && head[3] != '\r'))
    throw Error(msg(path, ": not a PLY file (no 'ply' magic)"));
  std::string format;
  std::vector<PlyElement> elements;
  long long header_bytes = -1;
  int line = 1;
  for (size_t pos = head.find('\n') + 1; pos > 0 && pos < head.size(); ++line) {
    size_t e = head.find('\n', pos);
    if (e == std::string::npos) break;  // no complete end_header line within the limit
    std::istringstream ls(head.substr(pos, e - pos));
    pos = e + 1;
    std::vector<std::string> t;
    for (std::string w; ls >> w;) t.push_back(w);
    auto bad = [&](const std::string& what) { return Error(msg(path, ": PLY header line ", line + 1, ": ", what)); };
    if (t.empty()) throw bad("empty line");
    const std::string& k = t[0];
    if (k == "end_header") {
      if (t.size() != 1) throw bad("expected 'end_header' alone");
      header_bytes = (long long)pos;
      break;
    }
    if (k == "comment" || k == "obj_info") {
      if (std::find(t.begin(), t.end(), "end_header") != t.end()) throw bad("'end_header' inside a comment");
    } else if (k == "format") {
      if (!format.empty()) throw bad("a second 'format' line");
      if (t.size() != 3 || t[2] != "1.0" ||
          (t[1] != "ascii" && t[1] != "binary_little_endian" && t[1] != "binary_big_endian"))
        throw bad("expected 'format ascii|binary_little_endian|binary_big_endian 1.0'");
      format = t[1];
    } else if (k == "element") {
      if (format.empty()) throw bad("'element' before the 'format' line");
      if (t.size() != 3 || !ply_name_ok(t[1])) throw bad("expected 'element NAME COUNT'");
      for (auto& el : elements)
        if (el.name == t[1]) throw bad(msg("element '", t[1], "' declared twice (first on line ", el.line, ")"));
      const std::string& c = t[2];
      if (c.size() > 10 || !std::all_of(c.begin(), c.end(), [](char ch) { return ch >= '0' && ch <= '9'; }))
        throw bad(msg("element ", t[1], ": count '", printable(c), "' is not an integer in [0, 2147483647]"));
      PlyElement el;
      el.name = t[1];
      el.count = std::stoll(c);
      el.line = line + 1;
      if (el.count > 2147483647LL)
        throw bad(msg("element ", t[1], ": count ", c, " is not an integer in [0, 2147483647]"));
      elements.push_back(el);
    } else if (k == "property") {
      if (elements.empty()) throw bad("'property' before any 'element'");
      PlyProperty p;
      if (t.size() == 5 && t[1] == "list") {
        p.count_size = ply_type_size(t[2]);
        p.size = ply_type_size(t[3]);
        p.name = t[4];
        if (p.count_size == 0 || p.size == 0 || t[2] == "float" || t[2] == "double" || t[2] == "float32" ||
            t[2] == "float64")
          throw bad(msg("property list ", printable(t[4]),
                        ": expected an integer length type and a known item type, got '", printable(t[2]), "' and '",
                        printable(t[3]), "'"));
      } else if (t.size() == 3) {
        p.size = ply_type_size(t[1]);
        p.name = t[2];
        if (p.size == 0) throw bad(msg("property ", printable(t[2]), ": unknown type '", printable(t[1]), "'"));
      } else {
        throw bad("expected 'property TYPE NAME' or 'property list COUNT_TYPE ITEM_TYPE NAME'");
      }
      if (!ply_name_ok(p.name)) throw bad(msg("property name '", printable(p.name), "' is not a plain name"));
      for (auto& q : elements.back().props)
        if (q.name == p.name) throw bad(msg("property ", p.name, " declared twice in element ", elements.back().name));
      elements.back().props.push_back(p);
    } else {
      throw bad(msg("unknown keyword '", printable(k),
                    "' (expected format, comment, obj_info, element, property or end_header)"));
    }
  }
  if (header_bytes < 0)
    throw Error(msg(path, ": PLY header has no end_header line",
                    file_bytes > (long long)kMaxHeader ? msg(" in its first ", kMaxHeader, " bytes") : std::string(),
                    " (truncated or corrupt header)"));
  if (format.empty()) throw Error(msg(path, ": PLY header has no 'format' line"));
  long long nv = -1, nf = -1;
  for (auto& el : elements) {
    auto has = [&](const char* n, bool list) {
      for (auto& p : el.props)
        if (p.name == n && (p.count_size > 0) == list) return true;
      return false;
    };
    if (el.name == "vertex") {
      nv = el.count;
      for (const char* c : {"x", "y", "z"})
        if (!has(c, false))
          throw Error(msg(path, ": PLY element vertex (line ", el.line, ") has no scalar property ", c));
    } else if (el.name == "face") {
      nf = el.count;
      if (!has("vertex_indices", true) && !has("vertex_index", true))
        throw Error(msg(path, ": PLY element face (line ", el.line, ") has no list property vertex_indices"));
    }
    if (el.props.empty() && el.count > 0)
      throw Error(msg(path, ": PLY element ", el.name, " (line ", el.line, ") declares ", el.count,
                      " items without properties"));
  }
  if (nv < 0 || nf < 0) throw Error(msg(path, ": PLY header lacks 'element vertex' or 'element face'"));
  // The least data each element can take: binary, the exact scalar sizes plus each list's length
  // field (and 3 indices for a face, fewer make no triangle); ascii, 2 bytes (a digit and a
  // separator) per number. Refused before OpenMesh reserves memory for the counts.
  const bool ascii = format == "ascii";
  const long long data_bytes = file_bytes - header_bytes;
  long long need = 0;
  for (auto& el : elements) {
    long long per = 0;
    for (auto& p : el.props) {
      const long long items = p.count_size == 0                                                                 ? 0
                              : (el.name == "face" && (p.name == "vertex_indices" || p.name == "vertex_index")) ? 3
                                                                                                                : 0;
      per += ascii ? 2 * (1 + items) : (p.count_size == 0 ? p.size : p.count_size + items * p.size);
    }
    const long long before = need;
    need += el.count * per;
    if ((ascii ? need - 1 : need) > data_bytes)
      throw Error(msg(path, ": PLY 'element ", el.name, " ", el.count, "' (line ", el.line, ") needs at least ",
                      el.count * per, " bytes (", per, " per ", el.name, ", ", format, ")",
                      before ? msg(" after the ", before, " of the elements before it") : std::string(),
                      "; the file has ", data_bytes, " bytes after the header (truncated file or wrong count?)"));
  }
  return {nv, nf};
}

}  // namespace mg::mesh
