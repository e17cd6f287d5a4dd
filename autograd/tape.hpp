#pragma once
// The reverse-mode engine: nodes, the tape, backward().
//
// A Node holds a value, its gradient (allocated on first use) and, for op results, the input nodes
// and the closure computing the inputs' gradients. Every op result that needs a gradient is
// appended to a thread_local tape in creation order, which is a topological order, so backward()
// is a reverse walk. Leaves (parameters, constants) are never on the tape; their grads persist
// across backward() calls until zeroed. Each backward closure ACCUMULATES (+=) into its inputs'
// grads, so a value used twice receives the sum of both uses.
#include <atomic>
#include <functional>
#include <memory>
#include <utility>
#include <vector>

#include "autograd/base/error.hpp"
#include "autograd/profile.hpp"
#include "autograd/tensor.hpp"

namespace mg::ag {

namespace detail {
inline std::atomic<int64_t>& live_counter() {
  static std::atomic<int64_t> n{0};
  return n;
}
inline int& no_grad_depth() {
  thread_local int depth = 0;
  return depth;
}
}  // namespace detail

inline size_t live_nodes() { return size_t(detail::live_counter().load()); }
inline bool grad_enabled() { return detail::no_grad_depth() == 0; }

// While alive, ops record nothing and their results need no grad (evaluation, numeric gradients).
class NoGrad {
 public:
  NoGrad() { ++detail::no_grad_depth(); }
  ~NoGrad() { --detail::no_grad_depth(); }
  NoGrad(const NoGrad&) = delete;
  NoGrad& operator=(const NoGrad&) = delete;
};

template <typename T>
struct Node {
  using Ptr = std::shared_ptr<Node>;
  Tensor<T> value;
  Tensor<T> grad;  // empty until ensure_grad()
  bool requires_grad = false;
  bool leaf = true;  // false for an op result that was recorded (it stays false after backward)
  bool on_tape = false;
  const char* op = "constant";
  std::vector<Ptr> inputs;
  // Reads this->grad (and whatever it captured) and accumulates into the inputs' grads.
  std::function<void(Node&)> backward;

  Node() { ++detail::live_counter(); }
  ~Node() { --detail::live_counter(); }
  Node(const Node&) = delete;
  Node& operator=(const Node&) = delete;

  Tensor<T>& ensure_grad() {
    if (grad.shape() != value.shape()) grad = Tensor<T>(value.shape());
    return grad;
  }
  // The grad of input i to accumulate into, or nullptr when that input needs none.
  Tensor<T>* grad_in(size_t i) { return inputs[i]->requires_grad ? &inputs[i]->ensure_grad() : nullptr; }
  // For a backward that writes every element of input i's grad: when that grad does not exist yet
  // it is allocated uninitialised and *fresh is set, and the op stores instead of adding -- no zero
  // pass and no read of zeros (an activation's grad is usually first made by its one consumer).
  Tensor<T>* grad_in_for_write(size_t i, bool* fresh) {
    Node& x = *inputs[i];
    *fresh = false;
    if (!x.requires_grad) return nullptr;
    if (x.grad.shape() != x.value.shape()) {
      x.grad = Tensor<T>::uninit(x.value.shape());
      *fresh = true;
    }
    return &x.grad;
  }
  const Tensor<T>& in(size_t i) const { return inputs[i]->value; }
};

template <typename T>
class Var {
 public:
  using scalar_type = T;  // lets scale(x, 0.5) deduce T from x alone
  Var() = default;
  explicit Var(typename Node<T>::Ptr n) : n_(std::move(n)) {}

  const Tensor<T>& value() const { return node().value; }
  Tensor<T>& value() { return node().value; }
  // Same shape as value; zero on first access; accumulates over backward() calls.
  Tensor<T>& grad() { return node().ensure_grad(); }
  const Shape& shape() const { return node().value.shape(); }
  int64_t numel() const { return node().value.numel(); }
  bool requires_grad() const { return node().requires_grad; }
  bool defined() const { return n_ != nullptr; }
  const char* op_name() const { return node().op; }
  void zero_grad() { node().ensure_grad().zero(); }

  Node<T>& node() const {
    if (!n_) throw Error("Var: use of a null handle");
    return *n_;
  }
  const typename Node<T>::Ptr& ptr() const { return n_; }

 private:
  typename Node<T>::Ptr n_;
};

template <typename T>
std::vector<typename Node<T>::Ptr>& tape() {
  thread_local std::vector<typename Node<T>::Ptr> nodes;
  return nodes;
}
template <typename T>
size_t tape_size() {
  return tape<T>().size();
}
template <typename T>
void clear_tape() {
  for (auto& n : tape<T>())
    if (n) n->on_tape = false;
  tape<T>().clear();
}

template <typename T>
Var<T> parameter(Tensor<T> value) {
  auto n = std::make_shared<Node<T>>();
  n->value = std::move(value);
  n->requires_grad = true;
  n->op = "parameter";
  return Var<T>(std::move(n));
}
// value and grad are typically views into a parameter arena and an arena of gradients.
template <typename T>
Var<T> parameter(Tensor<T> value, Tensor<T> grad) {
  if (grad.shape() != value.shape())
    throw Error(msg("parameter: value shape ", shape_str(value.shape()), " and grad shape ", shape_str(grad.shape()),
                    " differ"));
  auto v = parameter(std::move(value));
  v.node().grad = std::move(grad);
  return v;
}
template <typename T>
Var<T> constant(Tensor<T> value) {
  auto n = std::make_shared<Node<T>>();
  n->value = std::move(value);
  return Var<T>(std::move(n));
}

namespace detail {
// For the profile's byte estimate of a backward: the output's gradient read, and each input's
// gradient that needs one read and written (accumulated).
template <typename T>
double grad_bytes(const Node<T>& n) {
  double b = double(n.grad.numel());
  for (auto& in : n.inputs)
    if (in->requires_grad) b += 2.0 * double(in->value.numel());
  return b * sizeof(T);
}

template <typename T>
bool any_requires_grad(const std::vector<Var<T>>& inputs) {
  if (!grad_enabled()) return false;
  for (auto& v : inputs)
    if (v.requires_grad()) return true;
  return false;
}
}  // namespace detail

// The one way a node gets on the tape. Ops inside autograd/ pass a closure over the Node (its
// inputs' values, its own value and grad); when no input needs a grad, or under NoGrad, the
// result is a plain constant and nothing is recorded.
template <typename T, typename F>
Var<T> make_result(const char* op, Tensor<T> value, const std::vector<Var<T>>& inputs, F&& backward) {
  if (OpProfile::on()) {
    double in_bytes = 0;
    for (auto& v : inputs)
      if (v.defined()) in_bytes += double(v.value().numel()) * sizeof(T);
    OpProfile::forward_done(op, double(value.numel()) * sizeof(T), in_bytes);
  }
  auto n = std::make_shared<Node<T>>();
  n->value = std::move(value);
  n->op = op;
  if (detail::any_requires_grad(inputs)) {
    n->requires_grad = true;
    n->leaf = false;
    n->on_tape = true;
    n->inputs.reserve(inputs.size());
    for (auto& v : inputs) n->inputs.push_back(v.ptr());
    n->backward = std::forward<F>(backward);
    tape<T>().push_back(n);
  }
  return Var<T>(std::move(n));
}

// A custom op defined outside autograd/ (e.g. ChebConv in layers/). backward receives the
// output's gradient and the inputs' gradients (nullptr where an input needs none) and must
// ACCUMULATE into them; whatever else it needs it captures. An empty backward is allowed for
// ops that cannot be differentiated: backward() then throws naming the op if a gradient
// reaches it.
template <typename T>
using BackwardFn = std::function<void(const Tensor<T>& grad_out, const std::vector<Tensor<T>*>& grad_in)>;

// As record, for a backward that may store into some inputs' grads instead of adding: for an input
// i with stores[i], fresh[i] is set when its grad did not exist yet and was allocated uninitialised
// (not zeroed), and the backward must then write every element of it; every other grad it adds
// into starts at zero, as with record. An activation's grad is usually first made by its one
// consumer: a layer that stores its dx saves the zero pass and the read of the zeros
// (bench/README.md, "Fresh input grads").
template <typename T>
using WritingBackwardFn = std::function<void(const Tensor<T>& grad_out, const std::vector<Tensor<T>*>& grad_in,
                                             const std::vector<bool>& fresh)>;

template <typename T>
Var<T> record_writing(const char* op_name, Tensor<T> value, std::vector<Var<T>> inputs, std::vector<bool> stores,
                      WritingBackwardFn<T> backward) {
  for (size_t i = 0; i < inputs.size(); ++i)
    if (!inputs[i].defined()) throw Error(msg(op_name, ": input ", i, " is a null Var"));
  std::function<void(Node<T>&)> fn;
  if (backward)
    fn = [bw = std::move(backward), stores = std::move(stores)](Node<T>& n) {
      std::vector<Tensor<T>*> g(n.inputs.size());
      std::vector<bool> fresh(n.inputs.size(), false);
      for (size_t i = 0; i < g.size(); ++i) {
        bool f = false;
        g[i] = i < stores.size() && stores[i] ? n.grad_in_for_write(i, &f) : n.grad_in(i);
        fresh[i] = f;
      }
      bw(n.grad, g, fresh);
    };
  return make_result(op_name, std::move(value), inputs, std::move(fn));
}

template <typename T>
Var<T> record(const char* op_name, Tensor<T> value, std::vector<Var<T>> inputs, BackwardFn<T> backward) {
  WritingBackwardFn<T> adding;  // stores into no input's grad
  if (backward)
    adding = [bw = std::move(backward)](const Tensor<T>& grad_out, const std::vector<Tensor<T>*>& grad_in,
                                        const std::vector<bool>&) { bw(grad_out, grad_in); };
  return record_writing(op_name, std::move(value), std::move(inputs), {}, std::move(adding));
}

// Seeds d loss / d loss = 1, walks the tape in reverse, then clears it. Each node leaves the tape
// as soon as its closure has run, so activations and their grads are freed during the walk
// (unless the caller holds a handle). after_node(k), when given, runs once node k of the tape is
// done: every gradient that only nodes k and later feed is then final (data parallelism sends
// those while the walk goes on, layers/dist/grad_sync.hpp).
template <typename T>
void backward(const Var<T>& loss, const std::function<void(size_t)>& after_node = nullptr) {
  Node<T>& root = loss.node();
  if (root.value.numel() != 1)
    throw Error(msg("backward: the loss must have one element, got shape ", shape_str(root.value.shape())));
  if (!root.requires_grad)
    throw Error("backward: the loss does not depend on any parameter (or was computed under NoGrad)");
  if (!root.leaf && !root.on_tape)
    throw Error(
        msg("backward: the loss (op '", root.op, "') is no longer on the tape (already backpropagated or cleared)"));
  root.ensure_grad()[0] += T(1);
  auto& nodes = tape<T>();
  try {
    for (size_t k = nodes.size(); k-- > 0;) {
      Node<T>& n = *nodes[k];
      if (n.grad.shape() == n.value.shape() && n.value.numel() > 0 && !n.inputs.empty()) {
        if (!n.backward) throw Error(msg("backward: op '", n.op, "' has no backward (it cannot be differentiated)"));
        const auto begun = OpProfile::on() ? OpProfile::Clock::now() : OpProfile::Clock::time_point{};
        n.backward(n);
        if (OpProfile::on()) OpProfile::backward_done(n.op, begun, detail::grad_bytes(n));
      }
      n.backward = nullptr;
      n.inputs.clear();
      // Every consumer of node k came later on the tape and is done, so nothing needs its value or
      // grad any more: drop the tape's handle, and unless the caller holds a Var to it, both go
      // back to the allocator now, ready for the grads of earlier nodes. Without this a step's
      // peak held every activation AND every activation gradient until the end of backward.
      n.on_tape = false;
      nodes[k].reset();
      if (after_node) after_node(k);
    }
  } catch (...) {
    clear_tape<T>();
    throw;
  }
  clear_tape<T>();
}

}  // namespace mg::ag
