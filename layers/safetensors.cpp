// safetensors writer and validating reader (format: safetensors.hpp).
#include "layers/safetensors.hpp"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <limits>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "autograd/base/atomic_file.hpp"
#include "autograd/base/error.hpp"

namespace mg::nn {

namespace {

// A header larger than this is not a checkpoint of ours but a corrupt length field.
constexpr uint64_t kMaxHeaderBytes = uint64_t(100) << 20;

// numel of a shape, or -1 when a dimension is negative or the product overflows.
int64_t checked_numel(const std::vector<int64_t>& shape) {
  int64_t n = 1;
  for (int64_t d : shape) {
    if (d < 0) return -1;
    if (d != 0 && n > std::numeric_limits<int64_t>::max() / d) return -1;
    n *= d;
  }
  return n;
}

}  // namespace

size_t dtype_size(const std::string& dtype) {
  if (dtype == "F64" || dtype == "I64" || dtype == "U64") return 8;
  if (dtype == "F32" || dtype == "I32" || dtype == "U32") return 4;
  if (dtype == "F16" || dtype == "BF16" || dtype == "I16" || dtype == "U16") return 2;
  if (dtype == "U8" || dtype == "I8" || dtype == "BOOL") return 1;
  return 0;
}

std::string shape_string(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

void SafetensorsWriter::add(const std::string& name, const std::string& dtype, std::vector<int64_t> shape,
                            const void* data) {
  if (name.empty() || name == "__metadata__") throw Error(msg("safetensors: invalid tensor name '", name, "'"));
  if (dtype_size(dtype) == 0) throw Error(msg("safetensors: tensor '", name, "': unknown dtype '", dtype, "'"));
  int64_t n = checked_numel(shape);
  if (n < 0) throw Error(msg("safetensors: tensor '", name, "': invalid shape ", shape_string(shape)));
  for (auto& it : items_)
    if (it.name == name) throw Error(msg("safetensors: tensor '", name, "' added twice"));
  items_.push_back({name, dtype, std::move(shape), data, size_t(n) * dtype_size(dtype)});
}

void SafetensorsWriter::write(const std::string& path) const {
  nlohmann::ordered_json header = nlohmann::ordered_json::object();
  if (!metadata_.empty()) header["__metadata__"] = metadata_;
  uint64_t offset = 0;
  for (auto& it : items_) {
    header[it.name] = {{"dtype", it.dtype}, {"shape", it.shape}, {"data_offsets", {offset, offset + it.bytes}}};
    offset += it.bytes;
  }
  std::string text = header.dump();
  text.append((8 - text.size() % 8) % 8, ' ');  // the reference writer aligns the byte buffer to 8
  uint64_t n = text.size();
  unsigned char len[8];
  for (int i = 0; i < 8; ++i) len[i] = (unsigned char)(n >> (8 * i));
  AtomicFile f(path);
  f.write(len, 8);
  f.write(text);
  for (auto& it : items_) f.write(it.data, it.bytes);
  f.commit();
}

SafetensorsReader::SafetensorsReader(std::string path) : path_(std::move(path)) {
  std::FILE* raw = std::fopen(path_.c_str(), "rb");
  if (!raw) throw Error(msg(path_, ": cannot open (", std::strerror(errno), ")"));
  file_.reset(raw, [](std::FILE* f) { std::fclose(f); });
  if (std::fseek(raw, 0, SEEK_END) != 0) throw Error(msg(path_, ": cannot seek"));
  const long size_l = std::ftell(raw);
  if (size_l < 0) throw Error(msg(path_, ": cannot determine the file size"));
  const uint64_t size = uint64_t(size_l);
  std::rewind(raw);
  if (size < 8)
    throw Error(msg(path_, ": truncated safetensors file (", size, " bytes, need at least 8 for the header length)"));
  unsigned char len[8];
  if (std::fread(len, 1, 8, raw) != 8) throw Error(msg(path_, ": cannot read the header length"));
  uint64_t n = 0;
  for (int i = 0; i < 8; ++i) n |= uint64_t(len[i]) << (8 * i);
  if (n > size - 8)
    throw Error(msg(path_, ": header length ", n, " exceeds the file (", size - 8,
                    " bytes after the length field); truncated or not a safetensors file"));
  if (n > kMaxHeaderBytes) throw Error(msg(path_, ": header length ", n, " is absurd (limit ", kMaxHeaderBytes, ")"));
  std::string text(size_t(n), '\0');
  if (n && std::fread(text.data(), 1, size_t(n), raw) != n) throw Error(msg(path_, ": cannot read the header"));
  data_start_ = 8 + n;
  const uint64_t data_size = size - data_start_;

  nlohmann::json header;
  try {
    header = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw Error(msg(path_, ": header is not valid JSON (", printable(e.what(), 400), ")"));
  }
  if (!header.is_object()) throw Error(msg(path_, ": header must be a JSON object"));
  std::vector<std::pair<uint64_t, uint64_t>> ranges;
  for (auto& [name, e] : header.items()) {
    if (name == "__metadata__") {
      if (!e.is_object()) throw Error(msg(path_, ": __metadata__ must be an object of strings"));
      for (auto& [k, v] : e.items()) {
        if (!v.is_string()) throw Error(msg(path_, ": __metadata__ value '", printable(k), "' must be a string"));
        metadata_[k] = v.get<std::string>();
      }
      continue;
    }
    const std::string where = msg(path_, ": tensor '", printable(name), "'");
    if (!e.is_object() || !e.contains("dtype") || !e.contains("shape") || !e.contains("data_offsets"))
      throw Error(where + ": entry needs dtype, shape and data_offsets");
    SafetensorsEntry ent;
    if (!e["dtype"].is_string() || dtype_size(e["dtype"].get<std::string>()) == 0)
      throw Error(msg(where, ": unknown dtype ", printable(e["dtype"].dump())));
    ent.dtype = e["dtype"].get<std::string>();
    if (!e["shape"].is_array()) throw Error(where + ": shape must be an array");
    for (auto& d : e["shape"]) {
      if (!d.is_number_integer() || d.get<int64_t>() < 0)
        throw Error(msg(where, ": invalid shape ", printable(e["shape"].dump())));
      ent.shape.push_back(d.get<int64_t>());
    }
    auto& off = e["data_offsets"];
    if (!off.is_array() || off.size() != 2 || !off[0].is_number_unsigned() || !off[1].is_number_unsigned())
      throw Error(msg(where, ": data_offsets must be [begin, end], got ", printable(off.dump())));
    ent.begin = off[0].get<uint64_t>();
    ent.end = off[1].get<uint64_t>();
    if (ent.begin > ent.end || ent.end > data_size)
      throw Error(msg(where, ": data_offsets [", ent.begin, ", ", ent.end, "] out of range (data buffer holds ",
                      data_size, " bytes; truncated file?)"));
    const int64_t numel = checked_numel(ent.shape);
    if (numel < 0 || uint64_t(numel) > std::numeric_limits<uint64_t>::max() / dtype_size(ent.dtype) ||
        uint64_t(numel) * dtype_size(ent.dtype) != ent.end - ent.begin)
      throw Error(msg(where, ": shape ", shape_string(ent.shape), " of ", ent.dtype, " does not match its ",
                      ent.end - ent.begin, " data bytes"));
    ranges.push_back({ent.begin, ent.end});
    entries_.emplace(name, std::move(ent));
  }
  // Loading a checkpoint holds all of its tensors in memory: refuse one that cannot fit before any
  // caller allocates for it (only a huge, e.g. sparse, file gets here: offsets lie inside the file).
  uint64_t total = 0;
  for (auto& r : ranges) total += r.second - r.first;
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGE_SIZE);
  if (pages > 0 && page > 0 && double(total) > double(pages) * double(page))
    throw Error(msg(path_, ": its tensors need ", double(total) / 1e9, " GB (", total,
                    " bytes), more than this machine's ", double(pages) * double(page) / 1e9, " GB of memory"));
  std::sort(ranges.begin(), ranges.end());
  for (size_t i = 1; i < ranges.size(); ++i)
    if (ranges[i].first < ranges[i - 1].second) throw Error(msg(path_, ": tensors overlap in the data buffer"));
}

const std::string& SafetensorsReader::metadata(const std::string& key) const {
  auto it = metadata_.find(key);
  if (it == metadata_.end()) throw Error(msg(path_, ": metadata key '", key, "' is missing"));
  return it->second;
}

const SafetensorsEntry& SafetensorsReader::entry(const std::string& name) const {
  auto it = entries_.find(name);
  if (it == entries_.end()) throw Error(msg(path_, ": tensor '", name, "' is missing"));
  return it->second;
}

void SafetensorsReader::read(const std::string& name, const std::string& dtype, const std::vector<int64_t>& shape,
                             void* dst) const {
  const SafetensorsEntry& e = entry(name);
  if (e.dtype != dtype) throw Error(msg(path_, ": tensor '", name, "' has dtype ", e.dtype, ", expected ", dtype));
  if (e.shape != shape)
    throw Error(
        msg(path_, ": tensor '", name, "' has shape ", shape_string(e.shape), ", expected ", shape_string(shape)));
  const uint64_t bytes = e.end - e.begin;
  if (std::fseek(file_.get(), long(data_start_ + e.begin), SEEK_SET) != 0 ||
      (bytes && std::fread(dst, 1, size_t(bytes), file_.get()) != bytes))
    throw Error(msg(path_, ": cannot read the data of tensor '", name, "'"));
}

}  // namespace mg::nn
