#include "models/train/rank_step.hpp"

#include <cmath>

#include "autograd/base/error.hpp"

namespace mg::model {

Part rank_part(size_t n, int rank, int ranks) {
  const size_t N = size_t(ranks), r = size_t(rank), base = n / N, extra = n % N;
  return {r * base + std::min(r, extra), base + (r < extra ? 1 : 0)};
}

ag::Tensor<float> part_rows(const ag::Tensor<float>& t, Part p) {
  if (p.begin == 0 && int64_t(p.count) == t.shape()[0]) return t;
  ag::Shape shape = t.shape();
  shape[0] = int64_t(p.count);
  ag::Tensor<float> out(shape);
  const int64_t row = t.numel() / t.shape()[0];
  std::copy(t.data() + int64_t(p.begin) * row, t.data() + int64_t(p.begin + p.count) * row, out.data());
  return out;
}

std::string agree(nn::dist::Comm& comm, const std::string& local) {
  if (!comm.distributed()) return local;
  const std::vector<double> flags = comm.allgather({local.empty() ? 0.0 : 1.0});
  for (int r = 0; r < comm.size(); ++r)
    if (flags[size_t(r)] != 0) {
      std::string what = local;
      comm.broadcast(what, r);
      return msg(what, " (on rank ", r, " of ", comm.size(), ")");
    }
  return "";
}

std::vector<double> global_terms(nn::dist::Comm& comm, const std::vector<double>& local, size_t count, size_t n) {
  if (!comm.distributed()) return local;
  std::vector<double> mine = local;
  mine.push_back(double(count));
  const std::vector<double> all = comm.allgather(mine);
  const size_t k = local.size(), row = k + 1;
  std::vector<double> out(k, 0.0);
  for (int r = 0; r < comm.size(); ++r) {
    const double c = all[size_t(r) * row + k];
    if (c == 0) continue;
    for (size_t t = 0; t < k; ++t) out[t] += c / double(n) * all[size_t(r) * row + t];
  }
  return out;
}

namespace {

uint64_t fnv1a(const void* data, size_t bytes) {
  uint64_t h = 1469598103934665603ull;
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < bytes; ++i) h = (h ^ p[i]) * 1099511628211ull;
  return h;
}

// A 64-bit hash as two doubles, each exact.
std::vector<double> halves(uint64_t h) { return {double(h & 0xffffffffu), double(h >> 32)}; }

// Every rank's `mine` against rank 0's: the first (rank, index) that differs, or rank -1.
std::pair<int, size_t> first_difference(nn::dist::Comm& comm, const std::vector<double>& mine,
                                        std::vector<double>& all) {
  all = comm.allgather(mine);
  for (int r = 1; r < comm.size(); ++r)
    for (size_t i = 0; i < mine.size(); ++i)
      if (all[size_t(r) * mine.size() + i] != all[i]) return {r, i};
  return {-1, 0};
}

}  // namespace

void check_same_run(nn::dist::Comm& comm, const std::string& resolved_config, int64_t parameters, int64_t meshes,
                    int64_t vertices, int64_t augmented) {
  if (!comm.distributed()) return;
  std::vector<double> mine = halves(fnv1a(resolved_config.data(), resolved_config.size()));
  mine.insert(mine.end(), {double(parameters), double(meshes), double(vertices), double(augmented)});
  std::vector<double> all;
  const auto [r, i] = first_difference(comm, mine, all);
  if (r < 0) return;
  const char* what[] = {"configuration",       "configuration", "parameter count",
                        "prepared mesh count", "vertex count",  "augmented identity count"};
  throw nn::dist::AgreedError(
      msg("rank ", r, " of ", comm.size(), " has another ", what[i], " than rank 0 (",
          i < 2 ? std::string("the configs differ") : msg(all[size_t(r) * mine.size() + i], " vs ", all[i]),
          "): every rank must train the same config on the same prepared data"));
}

void check_replicas(nn::dist::Comm& comm, const float* values, int64_t n, int64_t step) {
  std::vector<double> all;
  const int r = first_difference(comm, halves(fnv1a(values, size_t(n) * sizeof(float))), all).first;
  if (r >= 0)
    throw nn::dist::AgreedError(msg("rank ", r, "'s parameters differ from rank 0's after global step ", step));
}

}  // namespace mg::model
