#pragma once
// ParamStore: every parameter of a model in ONE value arena and ONE gradient arena (llm.c style),
// each parameter a named view into both ("id.enc.cheb0.theta").
//
// Two phases. Modules declare their parameters in their constructors (add(name, initial value));
// the first var() or an explicit allocate() then lays all of them out, 64-byte aligned, in the
// arenas and creates the leaves with ag::parameter(value view, grad view). After that the layout is
// fixed (add() throws), so the optimiser and the checkpoint code can walk the arenas directly.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "autograd/autograd.hpp"

namespace mg::nn {

using ag::Shape;
using ag::Tensor;
using ag::Var;

template <typename T>
class ParamStore {
 public:
  struct Entry {
    std::string name;
    Shape shape;
    int64_t offset = 0;  // into the arenas, in elements (a multiple of 64 bytes)
    int64_t numel = 0;
    Tensor<T> init;  // the initial value until allocate(), then empty
    Var<T> var;      // defined after allocate()
  };

 private:
  struct Impl;  // declared before Param names it (clang requires it; GCC looks ahead)

 public:
  // A module's handle on one of its parameters; cheap to copy, valid as long as any copy of the store lives.
  class Param {
   public:
    Param() = default;
    Var<T> var() const {
      if (!impl_) throw Error("Param: use of an unset parameter handle");
      impl_->allocate();
      return impl_->entries[index_].var;
    }
    const std::string& name() const { return impl_->entries[index_].name; }
    const Shape& shape() const { return impl_->entries[index_].shape; }
    bool defined() const { return impl_ != nullptr; }

   private:
    friend class ParamStore;
    Param(std::shared_ptr<typename ParamStore::Impl> impl, size_t index) : impl_(std::move(impl)), index_(index) {}
    std::shared_ptr<typename ParamStore::Impl> impl_;
    size_t index_ = 0;
  };

  ParamStore() : impl_(std::make_shared<Impl>()) {}

  // Declares parameter `name` with its initial value. Throws on a duplicate name or after allocation.
  Param add(const std::string& name, Tensor<T> init) {
    Impl& s = *impl_;
    if (s.allocated) throw Error(msg("ParamStore: cannot add '", name, "': the parameters are already allocated"));
    if (name.empty()) throw Error("ParamStore: a parameter needs a name");
    for (auto& e : s.entries)
      if (e.name == name) throw Error(msg("ParamStore: parameter '", name, "' declared twice"));
    Entry e;
    e.name = name;
    e.shape = init.shape();
    e.numel = init.numel();
    e.offset = s.total;
    s.total += round_up(e.numel);
    e.init = init.is_view() ? init.clone() : std::move(init);
    s.entries.push_back(std::move(e));
    return Param(impl_, s.entries.size() - 1);
  }

  void allocate() { impl_->allocate(); }
  bool allocated() const { return impl_->allocated; }

  const std::vector<Entry>& entries() const { return impl_->entries; }
  // Index of `name` in entries(); throws naming it when absent.
  size_t index(const std::string& name) const {
    for (size_t i = 0; i < impl_->entries.size(); ++i)
      if (impl_->entries[i].name == name) return i;
    throw Error(msg("ParamStore: no parameter named '", name, "'"));
  }
  Var<T> var(const std::string& name) const {
    impl_->allocate();
    return impl_->entries[index(name)].var;
  }
  // Arena size in elements (including alignment padding) and the arenas themselves.
  int64_t arena_size() const { return impl_->total; }
  int64_t num_parameters() const {
    int64_t n = 0;
    for (auto& e : impl_->entries) n += e.numel;
    return n;
  }
  T* values() { return impl_->allocate(), impl_->values.data(); }
  T* grads() { return impl_->allocate(), impl_->grads.data(); }
  const T* values() const { return impl_->allocate(), impl_->values.data(); }
  const T* grads() const { return impl_->allocate(), impl_->grads.data(); }
  void zero_grad() {
    impl_->allocate();
    impl_->grads.zero();
    ag::OpProfile::add_bytes(double(impl_->grads.numel()) * sizeof(T));  // the arena written (profile.hpp)
  }

  static int64_t round_up(int64_t n) {
    constexpr int64_t a = int64_t(64 / sizeof(T));
    return (n + a - 1) / a * a;
  }

 private:
  struct Impl {
    std::vector<Entry> entries;
    int64_t total = 0;
    bool allocated = false;
    Tensor<T> values, grads;  // owning, 64-byte aligned: the two arenas
    void allocate() {
      if (allocated) return;
      values = Tensor<T>(Shape{total});
      grads = Tensor<T>(Shape{total});
      for (auto& e : entries) {
        std::copy(e.init.data(), e.init.data() + e.numel, values.data() + e.offset);
        e.init = Tensor<T>();
        e.var = ag::parameter(Tensor<T>::view(values.data() + e.offset, e.shape),
                              Tensor<T>::view(grads.data() + e.offset, e.shape));
      }
      allocated = true;
    }
  };
  std::shared_ptr<Impl> impl_;
};

template <typename T>
using Param = typename ParamStore<T>::Param;

}  // namespace mg::nn
