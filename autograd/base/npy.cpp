#include "autograd/base/npy.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <type_traits>
#include <unistd.h>

#include "autograd/base/atomic_file.hpp"
#include "autograd/base/error.hpp"

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "npy I/O assumes a little-endian host");

namespace mg {

namespace {

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};
using File = std::unique_ptr<std::FILE, FileCloser>;

enum class Dtype { f4, f8, i4, i8 };

int64_t dtype_bytes(Dtype d) { return (d == Dtype::f4 || d == Dtype::i4) ? 4 : 8; }

struct Header {
  Dtype dtype = Dtype::f4;
  bool fortran = false;
  std::vector<int64_t> shape;
};

// The header is a Python dict literal, e.g. {'descr': '<f4', 'fortran_order': False, 'shape': (53, 9409, 3), }.
// We look up the three keys NumPy always writes; anything we cannot read is an error, not a guess.
size_t find_value(const std::string& path, const std::string& h, const std::string& key) {
  size_t k = h.find("'" + key + "'");
  if (k == std::string::npos) k = h.find("\"" + key + "\"");
  if (k == std::string::npos) throw Error(msg(path, ": .npy header has no '", key, "' entry: ", printable(h)));
  size_t c = h.find(':', k);
  if (c == std::string::npos) throw Error(msg(path, ": .npy header entry '", key, "' has no value: ", printable(h)));
  ++c;
  while (c < h.size() && std::isspace(static_cast<unsigned char>(h[c]))) ++c;
  return c;
}

Header parse_header(const std::string& path, const std::string& h) {
  Header out;
  size_t p = find_value(path, h, "descr");
  if (p >= h.size() || (h[p] != '\'' && h[p] != '"'))
    throw Error(
        msg(path, ": .npy 'descr' is not a simple dtype string (structured dtypes are not supported): ", printable(h)));
  size_t q = h.find(h[p], p + 1);
  if (q == std::string::npos) throw Error(msg(path, ": .npy 'descr' string is not terminated: ", printable(h)));
  std::string d = h.substr(p + 1, q - p - 1);
  if (d.size() == 3 && d[0] == '>')
    throw Error(
        msg(path, ": big-endian dtype '", printable(d), "' is not supported (expected '<f4', '<f8', '<i4' or '<i8')"));
  std::string base = d.size() == 3 && (d[0] == '<' || d[0] == '=' || d[0] == '|') ? d.substr(1) : d;
  if (base == "f4") out.dtype = Dtype::f4;
  else if (base == "f8") out.dtype = Dtype::f8;
  else if (base == "i4") out.dtype = Dtype::i4;
  else if (base == "i8") out.dtype = Dtype::i8;
  else throw Error(msg(path, ": unsupported dtype '", printable(d), "' (expected '<f4', '<f8', '<i4' or '<i8')"));

  p = find_value(path, h, "fortran_order");
  if (h.compare(p, 4, "True") == 0) out.fortran = true;
  else if (h.compare(p, 5, "False") == 0) out.fortran = false;
  else throw Error(msg(path, ": .npy 'fortran_order' is neither True nor False: ", printable(h)));
  if (out.fortran)
    throw Error(msg(path, ": fortran_order True is not supported (save with C order, np.ascontiguousarray)"));

  p = find_value(path, h, "shape");
  if (p >= h.size() || h[p] != '(') throw Error(msg(path, ": .npy 'shape' is not a tuple: ", printable(h)));
  size_t e = h.find(')', p);
  if (e == std::string::npos) throw Error(msg(path, ": .npy 'shape' tuple is not terminated: ", printable(h)));
  for (size_t i = p + 1; i < e;) {
    while (i < e && (std::isspace(static_cast<unsigned char>(h[i])) || h[i] == ',')) ++i;
    if (i >= e) break;
    if (!std::isdigit(static_cast<unsigned char>(h[i])))
      throw Error(msg(path, ": .npy 'shape' has a non-integer entry: ", printable(h.substr(p, e - p + 1))));
    int64_t v = 0;
    while (i < e && std::isdigit(static_cast<unsigned char>(h[i]))) {
      if (v > (std::numeric_limits<int64_t>::max() - 9) / 10)
        throw Error(msg(path, ": .npy 'shape' entry is absurdly large: ", printable(h.substr(p, e - p + 1))));
      v = v * 10 + (h[i++] - '0');
    }
    out.shape.push_back(v);
  }
  return out;
}

template <typename T>
constexpr const char* descr_of() {
  if constexpr (std::is_same_v<T, float>) return "<f4";
  else if constexpr (std::is_same_v<T, double>) return "<f8";
  else if constexpr (std::is_same_v<T, int32_t>) return "<i4";
  else return "<i8";
}

// Converts n stored S values to T; returns the index of the first value T cannot hold (a NaN,
// infinite or out-of-range float, or a too-large integer, read into an integer type), or -1.
// static_cast alone would be undefined behaviour for those (found by tests/fuzz/fuzz_npy).
template <typename S, typename T>
int64_t convert(const char* raw, int64_t n, T* out) {
  for (int64_t i = 0; i < n; ++i) {
    S s;
    std::memcpy(&s, raw + i * int64_t(sizeof(S)), sizeof(S));
    if constexpr (std::is_integral_v<T> && std::is_floating_point_v<S>) {
      // -2^63 and 2^63 are exact in floating point; the open upper bound keeps the cast defined.
      if (!(s >= S(std::numeric_limits<T>::min()) && s < -S(std::numeric_limits<T>::min()))) return i;
    } else if constexpr (std::is_integral_v<T> && sizeof(S) > sizeof(T)) {
      if (s < S(std::numeric_limits<T>::min()) || s > S(std::numeric_limits<T>::max())) return i;
    }
    out[i] = static_cast<T>(s);
  }
  return -1;
}

}  // namespace

template <typename T>
int64_t NpyArray<T>::size() const {
  int64_t n = 1;
  for (auto s : shape) n *= s;
  return n;
}

std::string shape_string(const std::vector<int64_t>& shape) {
  std::string s = "(";
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i) s += ", ";
    s += shape[i] < 0 ? std::string("#") : std::to_string(shape[i]);
  }
  if (shape.size() == 1) s += ",";
  return s + ")";
}

template <typename T>
NpyArray<T> read_npy(const std::string& path) {
  static_assert(sizeof(T) == 4 || sizeof(T) == 8, "read_npy: T must be float, double, int32_t or int64_t");
  File f(std::fopen(path.c_str(), "rb"));
  if (!f) throw Error(msg(path, ": cannot open (", std::strerror(errno), ")"));
  if (std::fseek(f.get(), 0, SEEK_END) != 0) throw Error(msg(path, ": cannot seek (not a regular file?)"));
  long file_size_l = std::ftell(f.get());
  if (file_size_l < 0) throw Error(msg(path, ": cannot determine the file size"));
  int64_t file_size = file_size_l;
  std::rewind(f.get());

  unsigned char pre[12];
  if (file_size < 10 || std::fread(pre, 1, 10, f.get()) != 10)
    throw Error(msg(path, ": not a .npy file (", file_size, " bytes, shorter than the 10-byte preamble)"));
  if (std::memcmp(pre, "\x93NUMPY", 6) != 0) throw Error(msg(path, ": not a .npy file (bad magic string)"));
  int major = pre[6], minor = pre[7];
  int64_t header_len = 0, prefix = 0;
  if (major == 1) {
    header_len = pre[8] | (pre[9] << 8);
    prefix = 10;
  } else if (major == 2 || major == 3) {
    if (std::fread(pre + 10, 1, 2, f.get()) != 2) throw Error(msg(path, ": truncated .npy preamble"));
    header_len = int64_t(pre[8]) | (int64_t(pre[9]) << 8) | (int64_t(pre[10]) << 16) | (int64_t(pre[11]) << 24);
    prefix = 12;
  } else {
    throw Error(msg(path, ": unsupported .npy format version ", major, ".", minor, " (expected 1.0, 2.0 or 3.0)"));
  }
  // Our headers are under 100 bytes and NumPy's own reader stops at 10000 by default: a longer one is
  // a corrupt length field, refused before the string for it is allocated (a sparse file could
  // otherwise be as long as the field says).
  constexpr int64_t kMaxHeaderBytes = int64_t(1) << 20;
  if (header_len > kMaxHeaderBytes)
    throw Error(msg(path, ": .npy header length ", header_len, " is absurd (limit ", kMaxHeaderBytes, " bytes)"));
  if (prefix + header_len > file_size)
    throw Error(msg(path, ": truncated .npy header (declares ", header_len, " bytes, file has ", file_size, ")"));
  std::string h(size_t(header_len), '\0');
  if (header_len && std::fread(h.data(), 1, size_t(header_len), f.get()) != size_t(header_len))
    throw Error(msg(path, ": cannot read the .npy header"));
  while (!h.empty() && (h.back() == '\n' || h.back() == ' ' || h.back() == '\0')) h.pop_back();
  Header hd = parse_header(path, h);

  // Size checks before allocating: overflow, file size, memory.
  int64_t n = 1;
  for (int64_t s : hd.shape) {
    if (s != 0 && n > std::numeric_limits<int64_t>::max() / 16 / s)
      throw Error(msg(path, ": shape ", shape_string(hd.shape), " is absurdly large"));
    n *= s;
  }
  int64_t data_bytes = n * dtype_bytes(hd.dtype), have = file_size - prefix - header_len;
  if (have < data_bytes)
    throw Error(msg(path, ": truncated data: shape ", shape_string(hd.shape), " of ", dtype_bytes(hd.dtype),
                    "-byte values needs ", data_bytes, " bytes, the file has ", have));
  if (have > data_bytes)
    throw Error(msg(path, ": ", have - data_bytes, " bytes after the data of shape ", shape_string(hd.shape),
                    " (header and file size disagree)"));
  long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGE_SIZE);
  if (pages > 0 && page > 0 && double(n) * sizeof(T) > double(pages) * double(page))
    throw Error(msg(path, ": shape ", shape_string(hd.shape), " needs ", double(n) * sizeof(T) / 1e9,
                    " GB, more than this machine's memory"));

  NpyArray<T> out;
  out.shape = hd.shape;
  out.data.resize(size_t(n));
  // Convert in chunks so a float32 file read as double does not need a second full-size buffer.
  const int64_t chunk = int64_t(1) << 20;
  std::vector<char> raw(size_t(std::min(n, chunk) * dtype_bytes(hd.dtype)));
  for (int64_t i = 0; i < n; i += chunk) {
    int64_t m = std::min(chunk, n - i);
    size_t bytes = size_t(m * dtype_bytes(hd.dtype));
    if (std::fread(raw.data(), 1, bytes, f.get()) != bytes) throw Error(msg(path, ": read error in the data"));
    int64_t bad = -1;
    switch (hd.dtype) {
      case Dtype::f4: bad = convert<float>(raw.data(), m, out.data.data() + i); break;
      case Dtype::f8: bad = convert<double>(raw.data(), m, out.data.data() + i); break;
      case Dtype::i4: bad = convert<int32_t>(raw.data(), m, out.data.data() + i); break;
      case Dtype::i8: bad = convert<int64_t>(raw.data(), m, out.data.data() + i); break;
    }
    if (bad >= 0) {
      static const char* stored[] = {"<f4", "<f8", "<i4", "<i8"};
      throw Error(msg(path, ": element ", i + bad, " (stored as '", stored[int(hd.dtype)],
                      "') is NaN, infinite or out of ", "range for the requested '", descr_of<T>(), "'"));
    }
  }
  return out;
}

template <typename T>
NpyArray<T> read_npy(const std::string& path, const std::vector<int64_t>& expected) {
  NpyArray<T> a = read_npy<T>(path);
  bool ok = a.shape.size() == expected.size();
  for (size_t i = 0; ok && i < expected.size(); ++i) ok = expected[i] < 0 || expected[i] == a.shape[i];
  if (!ok) throw Error(msg(path, ": shape ", shape_string(a.shape), " but expected ", shape_string(expected)));
  return a;
}

template <typename T>
void write_npy(const std::string& path, const std::vector<int64_t>& shape, const T* data) {
  int64_t n = 1;
  for (int64_t s : shape) {
    if (s < 0) throw Error(msg(path, ": cannot write a negative extent in shape ", shape_string(shape)));
    n *= s;
  }
  std::string h = msg("{'descr': '", descr_of<T>(), "', 'fortran_order': False, 'shape': ", shape_string(shape), ", }");
  // NumPy pads so that the data starts on a 64-byte boundary and the header ends with '\n'.
  size_t total = 10 + h.size() + 1;
  h.append((64 - total % 64) % 64, ' ');
  h += '\n';
  if (h.size() > 65535) throw Error(msg(path, ": .npy header too long for format 1.0 (", h.size(), " bytes)"));
  char pre[10] = {'\x93', 'N', 'U', 'M', 'P', 'Y', 1, 0, char(h.size() & 0xff), char(h.size() >> 8)};
  AtomicFile f(path);
  f.write(pre, 10);
  f.write(h);
  f.write(data, size_t(n) * sizeof(T));  // x86-64 is little-endian: the memory layout is the file layout
  f.commit();
}

#define MG_NPY_INSTANTIATE(T)                                                        \
  template struct NpyArray<T>;                                                       \
  template NpyArray<T> read_npy<T>(const std::string&);                              \
  template NpyArray<T> read_npy<T>(const std::string&, const std::vector<int64_t>&); \
  template void write_npy<T>(const std::string&, const std::vector<int64_t>&, const T*);
MG_NPY_INSTANTIATE(float)
MG_NPY_INSTANTIATE(double)
MG_NPY_INSTANTIATE(int32_t)
MG_NPY_INSTANTIATE(int64_t)
#undef MG_NPY_INSTANTIATE

}  // namespace mg
