#pragma once
// Checkpoints: a safetensors file (safetensors.hpp) holding
//   <name>                every parameter of the store, under its own name
//   adam.m/<name>, adam.v/<name>, adam.t/<name>   the Adam state (t as an I64 scalar), when saved
//   sgd.buf/<name>, sgd.t/<name>                  or the SGD state (the momentum buffer, t)
//   extra/<key>           any further tensors the caller adds (e.g. the normalisation min/max)
// and the "__metadata__" strings format, config (JSON text), step, epoch, seed, git_revision,
// has_optimizer and, for SGD, optimizer = "sgd" (an Adam file has no such key, so it is the same
// bytes as before SGD existed; a file with optimiser state and no key is Adam's).
// Written through AtomicFile (temporary + rename). Loading checks that the file holds exactly the
// store's parameters, each with the same dtype and shape, and says which one differs.
#include <map>
#include <string>

#include <nlohmann/json.hpp>

#include "layers/adam.hpp"
#include "autograd/base/build_revision.hpp"
#include "layers/safetensors.hpp"

namespace mg::nn {

inline constexpr const char* kCheckpointFormat = "meshgrad-checkpoint-1";

namespace detail {
// The names of one parameter's optimiser state, by rule: {first arena, second arena or "", t}.
struct OptimizerStateNames {
  std::string m, v, t;
};
inline OptimizerStateNames optimizer_state_names(OptimizerRule rule, const std::string& name) {
  if (rule == OptimizerRule::Sgd) return {"sgd.buf/" + name, "", "sgd.t/" + name};
  return {"adam.m/" + name, "adam.v/" + name, "adam.t/" + name};
}
}  // namespace detail

struct CheckpointMeta {
  nlohmann::json config = nlohmann::json::object();
  int64_t step = 0, epoch = 0;
  uint64_t seed = 0;
  std::string git_revision = build_revision();  // on save: this build's; on load: the file's
};

template <typename T>
void save_checkpoint(const std::string& path, const ParamStore<T>& store, const Adam<T>* adam,
                     const CheckpointMeta& meta, const std::map<std::string, Tensor<T>>& extra = {}) {
  if (adam && adam->sharded()) throw Error(msg(path, ": a sharded optimiser's state is gathered before it is saved"));
  SafetensorsWriter w;
  const T* values = store.values();
  for (auto& e : store.entries()) w.add<T>(e.name, e.shape, values + e.offset);
  if (adam) {
    for (size_t i = 0; i < store.entries().size(); ++i) {
      auto& e = store.entries()[i];
      const auto n = detail::optimizer_state_names(adam->rule(), e.name);
      w.add<T>(n.m, e.shape, adam->m().data() + e.offset);
      if (!n.v.empty()) w.add<T>(n.v, e.shape, adam->v().data() + e.offset);
      w.add<int64_t>(n.t, {}, &adam->steps()[i]);
    }
    if (adam->rule() != OptimizerRule::Adam) w.set_metadata("optimizer", optimizer_rule_name(adam->rule()));
  }
  for (auto& [key, t] : extra) w.add<T>("extra/" + key, t.shape(), t.data());
  w.set_metadata("format", kCheckpointFormat);
  w.set_metadata("config", meta.config.dump());
  w.set_metadata("step", std::to_string(meta.step));
  w.set_metadata("epoch", std::to_string(meta.epoch));
  w.set_metadata("seed", std::to_string(meta.seed));
  w.set_metadata("git_revision", meta.git_revision);
  w.set_metadata("has_optimizer", adam ? "1" : "0");
  w.write(path);
}

namespace detail {
inline int64_t meta_int(const SafetensorsReader& r, const std::string& key) {
  const std::string& s = r.metadata(key);
  try {
    size_t used = 0;
    long long v = std::stoll(s, &used);
    if (used != s.size()) throw std::invalid_argument(s);
    return v;
  } catch (const std::exception&) {
    throw Error(msg(r.path(), ": metadata '", key, "' is not an integer: '", printable(s), "'"));
  }
}
}  // namespace detail

// Loads parameters (and, when adam != nullptr, the optimiser state, which must be of adam's rule)
// in place; `extra` receives the extra/ tensors. Nothing is modified unless every check passes.
template <typename T>
CheckpointMeta load_checkpoint(const std::string& path, ParamStore<T>& store, Adam<T>* adam,
                               std::map<std::string, Tensor<T>>* extra = nullptr) {
  SafetensorsReader r(path);
  if (r.metadata("format") != kCheckpointFormat)
    throw Error(msg(path, ": format '", printable(r.metadata("format")), "', expected '", kCheckpointFormat, "'"));
  if (adam && adam->sharded()) throw Error(msg(path, ": a sharded optimiser's state is loaded whole, then scattered"));
  const bool has_opt = r.metadata("has_optimizer") == "1";
  if (adam && !has_opt) throw Error(msg(path, ": holds no optimiser state, but it was asked for"));
  OptimizerRule file_rule = OptimizerRule::Adam;
  if (has_opt && r.metadata().count("optimizer")) {
    const std::string& name = r.metadata("optimizer");
    if (name == optimizer_rule_name(OptimizerRule::Sgd)) file_rule = OptimizerRule::Sgd;
    else if (name != optimizer_rule_name(OptimizerRule::Adam))
      throw Error(msg(path, ": metadata 'optimizer' is '", printable(name), "', expected 'adam' or 'sgd'"));
  }
  if (adam && adam->rule() != file_rule)
    throw Error(msg(path, ": holds the state of optimiser rule '", optimizer_rule_name(file_rule), "', but rule '",
                    optimizer_rule_name(adam->rule()), "' was asked for"));

  // Every name in the file must be expected, and every expected name present with its shape and dtype.
  std::map<std::string, std::pair<std::string, Shape>> expect;
  for (auto& e : store.entries()) {
    expect[e.name] = {dtype_of<T>(), e.shape};
    if (has_opt) {
      const auto n = detail::optimizer_state_names(file_rule, e.name);
      expect[n.m] = {dtype_of<T>(), e.shape};
      if (!n.v.empty()) expect[n.v] = {dtype_of<T>(), e.shape};
      expect[n.t] = {"I64", Shape{}};
    }
  }
  for (auto& [name, ent] : r.entries())
    if (!expect.count(name) && name.rfind("extra/", 0) != 0)
      throw Error(msg(path, ": tensor '", printable(name), "' is not a parameter of this model"));
  for (auto& [name, want] : expect) {
    const SafetensorsEntry& ent = r.entry(name);  // throws "tensor 'x' is missing"
    if (ent.dtype != want.first)
      throw Error(msg(path, ": tensor '", name, "' has dtype ", ent.dtype, ", expected ", want.first));
    if (ent.shape != want.second)
      throw Error(msg(path, ": tensor '", name, "' has shape ", shape_string(ent.shape), ", expected ",
                      shape_string(want.second)));
  }
  CheckpointMeta meta;
  try {
    meta.config = nlohmann::json::parse(r.metadata("config"));
  } catch (const nlohmann::json::exception& e) {
    throw Error(msg(path, ": metadata 'config' is not valid JSON (", printable(e.what(), 400), ")"));
  }
  meta.step = detail::meta_int(r, "step");
  meta.epoch = detail::meta_int(r, "epoch");
  meta.seed = uint64_t(detail::meta_int(r, "seed"));
  meta.git_revision = r.metadata("git_revision");

  T* values = store.values();
  for (size_t i = 0; i < store.entries().size(); ++i) {
    auto& e = store.entries()[i];
    r.read<T>(e.name, e.shape, values + e.offset);
    if (adam) {
      const auto n = detail::optimizer_state_names(file_rule, e.name);
      r.read<T>(n.m, e.shape, adam->m().data() + e.offset);
      if (!n.v.empty()) r.read<T>(n.v, e.shape, adam->v().data() + e.offset);
      r.read<int64_t>(n.t, {}, &adam->steps()[i]);
    }
  }
  if (extra) {
    extra->clear();
    for (auto& [name, ent] : r.entries()) {
      if (name.rfind("extra/", 0) != 0) continue;
      Tensor<T> t(ent.shape);
      r.read<T>(name, ent.shape, t.data());
      extra->emplace(name.substr(6), std::move(t));
    }
  }
  return meta;
}

}  // namespace mg::nn
