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

void check_same_run(nn::dist::Comm& comm, const std::string& resolved_config, int64_t parameters, int64_t meshes,
                    int64_t vertices, int64_t augmented) {
  if (!comm.distributed()) return;
  uint64_t h = 1469598103934665603ull;  // FNV-1a of the resolved configuration
  for (unsigned char c : resolved_config) h = (h ^ c) * 1099511628211ull;
  const std::vector<double> mine = {double(h & 0xffffffffu), double(h >> 32), double(parameters), double(meshes),
                                    double(vertices), double(augmented)};
  const std::vector<double> all = comm.allgather(mine);
  const char* what[] = {"configuration", "configuration", "parameter count", "prepared mesh count", "vertex count",
                        "augmented identity count"};
  for (int r = 1; r < comm.size(); ++r)
    for (size_t i = 0; i < mine.size(); ++i)
      if (all[size_t(r) * mine.size() + i] != all[i])
        throw Error(msg("rank ", r, " of ", comm.size(), " has another ", what[i], " than rank 0 (",
                        i < 2 ? std::string("the configs differ") : msg(all[size_t(r) * mine.size() + i], " vs ", all[i]),
                        "): every rank must train the same config on the same prepared data"));
}

}  // namespace mg::model
