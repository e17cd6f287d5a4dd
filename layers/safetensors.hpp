#pragma once
// The safetensors file format (https://github.com/huggingface/safetensors, "Format"):
//   8 bytes   N, unsigned little-endian: length of the header
//   N bytes   JSON object {"<name>": {"dtype": "F32", "shape": [2, 3], "data_offsets": [begin, end]}, ...,
//             "__metadata__": {"<key>": "<string value>", ...}}, padded with spaces to a multiple of 8
//   rest      the byte buffer: tensor data, row-major, little-endian, at [begin, end) relative to its start
// The writer streams from caller-owned memory into an AtomicFile; the reader validates the whole header
// (sizes, JSON, dtypes, shapes, offsets) before anything is allocated, and reads tensors on demand.
#include <cstdint>
#include <cstdio>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace mg::nn {

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "safetensors I/O assumes a little-endian host");

// Bytes per element of a safetensors dtype ("F32", "F64", "I64", "I32", "U8"); 0 when unknown.
size_t dtype_size(const std::string& dtype);

template <typename T>
const char* dtype_of();
template <>
inline const char* dtype_of<float>() {
  return "F32";
}
template <>
inline const char* dtype_of<double>() {
  return "F64";
}
template <>
inline const char* dtype_of<int64_t>() {
  return "I64";
}
template <>
inline const char* dtype_of<int32_t>() {
  return "I32";
}

std::string shape_string(const std::vector<int64_t>& shape);  // "[2, 3]"

class SafetensorsWriter {
 public:
  // Registers a tensor; `data` (numel(shape) elements of dtype) must stay alive until write().
  void add(const std::string& name, const std::string& dtype, std::vector<int64_t> shape, const void* data);
  template <typename T>
  void add(const std::string& name, std::vector<int64_t> shape, const T* data) {
    add(name, dtype_of<T>(), std::move(shape), data);
  }
  void set_metadata(const std::string& key, const std::string& value) { metadata_[key] = value; }
  // Writes PATH.tmp, fsyncs, renames over PATH (a crash leaves the old file intact).
  void write(const std::string& path) const;

 private:
  struct Item {
    std::string name, dtype;
    std::vector<int64_t> shape;
    const void* data;
    size_t bytes;
  };
  std::vector<Item> items_;
  std::map<std::string, std::string> metadata_;
};

struct SafetensorsEntry {
  std::string dtype;
  std::vector<int64_t> shape;
  uint64_t begin = 0, end = 0;  // offsets into the byte buffer
};

class SafetensorsReader {
 public:
  // Opens and validates; throws mg::Error naming the file (and the tensor) on any inconsistency.
  explicit SafetensorsReader(std::string path);
  const std::string& path() const { return path_; }
  const std::map<std::string, std::string>& metadata() const { return metadata_; }
  // Throws "PATH: metadata key 'k' is missing".
  const std::string& metadata(const std::string& key) const;
  const std::map<std::string, SafetensorsEntry>& entries() const { return entries_; }
  bool has(const std::string& name) const { return entries_.count(name) != 0; }
  // Throws "PATH: tensor 'name' is missing".
  const SafetensorsEntry& entry(const std::string& name) const;
  // Reads tensor `name` into dst after checking that its dtype and shape are the expected ones.
  void read(const std::string& name, const std::string& dtype, const std::vector<int64_t>& shape, void* dst) const;
  template <typename T>
  void read(const std::string& name, const std::vector<int64_t>& shape, T* dst) const {
    read(name, dtype_of<T>(), shape, dst);
  }

 private:
  std::string path_;
  std::shared_ptr<std::FILE> file_;
  uint64_t data_start_ = 0;
  std::map<std::string, SafetensorsEntry> entries_;
  std::map<std::string, std::string> metadata_;
};

}  // namespace mg::nn
