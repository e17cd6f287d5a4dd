#pragma once
// What the ranks of a data-parallel run agree on in every step (docs/scale-out.md): which samples
// of a global batch each one takes, whether the step is good on every rank, and the global batch's
// loss terms. On a single process every function is the identity.
#include <cstdint>
#include <string>
#include <vector>

#include "autograd/tensor.hpp"
#include "layers/dist/comm.hpp"

namespace mg::model {

// This rank's part [begin, begin + count) of a batch of n samples: contiguous, in rank order, the
// first n % N ranks one sample more (a rank may get none when n < N).
struct Part {
  size_t begin = 0, count = 0;
};
Part rank_part(size_t n, int rank, int ranks);

// Rows [p.begin, p.begin + p.count) of a batch-sized tensor t (t itself when p is all of it).
ag::Tensor<float> part_rows(const ag::Tensor<float>& t, Part p);

// Every rank's verdict on a phase of the step ("" when fine, else what went wrong). Returns "" on
// every rank when all are fine, else, on every rank, the lowest failing rank's words naming it.
std::string agree(nn::dist::Comm& comm, const std::string& local);

// The global batch's value of each term from every rank's (its count samples' mean; NaN where a
// rank has none): Σ_r (count_r / n) term_r, in rank order.
std::vector<double> global_terms(nn::dist::Comm& comm, const std::vector<double>& local, size_t count, size_t n);

// Throws AgreedError on every rank when one rank's run differs from rank 0's in what must be the same (its
// configuration, the parameter count, the prepared data), naming the rank and what differs.
void check_same_run(nn::dist::Comm& comm, const std::string& resolved_config, int64_t parameters, int64_t meshes,
                    int64_t vertices, int64_t augmented);

// Throws AgreedError on every rank when one rank's n parameter values (a 64-bit hash of their
// bytes) differ from rank 0's after global step `step` (--check-replicas).
void check_replicas(nn::dist::Comm& comm, const float* values, int64_t n, int64_t step);

}  // namespace mg::model
