#pragma once
// Strict reading of a JSON object (a config section, a manifest): every key read is checked for
// its type, and finish() rejects the keys nobody read, naming the file, the dotted path and the
// known keys. A config is the user's to fix (UsageError, the default); a file a program wrote, such
// as PREP/manifest.json, is bad data (Blame::Data -> Error).
//   JsonFields t(root, "configs/demo.json", "train");
//   double lr = t.get("lr", 1e-4);            t.check(lr > 0, "lr", "a positive number");
//   auto stages = t.section("stages");         ... stages.finish();
//   t.finish();
#include <cstdint>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "autograd/base/error.hpp"
#include "autograd/base/read_file.hpp"

namespace mg {

class JsonFields {
 public:
  JsonFields(const nlohmann::json& j, std::string file, std::string path = "", Blame blame = Blame::Usage)
      : j_(j), file_(std::move(file)), path_(std::move(path)), blame_(blame) {
    if (!j_.is_object()) fail(blame_, msg(where(""), ": expected a JSON object, got ", j_.type_name()));
  }

  bool has(const std::string& key) const { return j_.contains(key); }
  bool is_boolean(const std::string& key) const { return j_.contains(key) && j_.at(key).is_boolean(); }

  template <typename T>
  T get(const std::string& key, const T& fallback) {
    seen_.insert(key);
    if (!j_.contains(key)) return fallback;
    return convert<T>(j_.at(key), key);
  }

  template <typename T>
  T required(const std::string& key) {
    seen_.insert(key);
    if (!j_.contains(key)) fail(blame_, msg(where(key), ": missing required key"));
    return convert<T>(j_.at(key), key);
  }

  // A nested object; absent -> an empty one (so every key takes its default).
  JsonFields section(const std::string& key) {
    seen_.insert(key);
    static const nlohmann::json empty = nlohmann::json::object();
    return JsonFields(j_.contains(key) ? j_.at(key) : empty, file_, path_.empty() ? key : path_ + "." + key, blame_);
  }

  // A nested object that must be present.
  JsonFields required_section(const std::string& key) {
    if (!j_.contains(key)) fail(blame_, msg(where(key), ": missing required key"));
    return section(key);
  }

  void check(bool ok, const std::string& key, const std::string& expected) const {
    if (!ok)
      fail(blame_, msg(where(key), ": expected ", expected, ", got ",
                       j_.contains(key) ? printable(j_.at(key).dump()) : "nothing"));
  }

  void finish() const {
    for (auto it = j_.begin(); it != j_.end(); ++it)
      if (!seen_.count(it.key())) {
        std::string known;
        for (auto& k : seen_) known += (known.empty() ? "" : ", ") + k;
        fail(blame_, msg(where(printable(it.key())), ": unknown key (known keys here: ", known, ")"));
      }
  }

  std::string where(const std::string& key) const {
    std::string p = path_.empty() ? key : (key.empty() ? path_ : path_ + "." + key);
    return file_ + (p.empty() ? "" : ": " + p);
  }

 private:
  template <typename T>
  T convert(const nlohmann::json& v, const std::string& key) const {
    if constexpr (std::is_same_v<T, bool>) {
      if (!v.is_boolean()) bad(key, "true or false", v);
      return v.get<bool>();
    } else if constexpr (std::is_integral_v<T>) {
      return integer<T>(v, key, v);
    } else if constexpr (std::is_floating_point_v<T>) {
      if (!v.is_number()) bad(key, "a number", v);
      return v.get<T>();
    } else if constexpr (std::is_same_v<T, std::string>) {
      if (!v.is_string()) bad(key, "a string", v);
      return v.get<std::string>();
    } else if constexpr (std::is_same_v<T, std::vector<int>> || std::is_same_v<T, std::vector<int64_t>>) {
      if (!v.is_array()) bad(key, "an array of integers", v);
      T out;
      for (auto& e : v) {
        if (!e.is_number_integer()) bad(key, "an array of integers", v);
        out.push_back(integer<typename T::value_type>(e, key, v));
      }
      return out;
    } else if constexpr (std::is_same_v<T, std::vector<std::string>>) {
      if (!v.is_array()) bad(key, "an array of strings", v);
      std::vector<std::string> out;
      for (auto& e : v) {
        if (!e.is_string()) bad(key, "an array of strings", v);
        out.push_back(e.get<std::string>());
      }
      return out;
    } else {
      static_assert(sizeof(T) == 0, "JsonFields: unsupported type");
    }
  }

  // nlohmann's get<T>() wraps a value T cannot hold (2^32 + 5 -> 5 for int): refuse it instead.
  template <typename T>
  T integer(const nlohmann::json& e, const std::string& key, const nlohmann::json& whole) const {
    if (!e.is_number_integer()) bad(key, "an integer", whole);
    const bool fits = e.is_number_unsigned()
                          ? e.get<uint64_t>() <= uint64_t(std::numeric_limits<T>::max())
                          : e.get<int64_t>() >= int64_t(std::numeric_limits<T>::min()) &&
                                (std::is_unsigned_v<T> || e.get<int64_t>() <= int64_t(std::numeric_limits<T>::max()));
    if (!fits)
      fail(blame_, msg(where(key), ": expected an integer in [", +std::numeric_limits<T>::min(), ", ",
                       +std::numeric_limits<T>::max(), "], got ", printable(whole.dump())));
    return e.get<T>();
  }

  [[noreturn]] void bad(const std::string& key, const char* expected, const nlohmann::json& v) const {
    fail(blame_, msg(where(key), ": expected ", expected, ", got ", printable(v.dump())));
  }

  const nlohmann::json& j_;
  std::string file_, path_;
  Blame blame_;
  std::set<std::string> seen_;
};

}  // namespace mg
