#pragma once
// A parallel loop over heavy, independent items (meshes, identities) that may throw: OpenMP
// static schedule, one progress line, and the error of the LOWEST failing item rethrown after the
// loop, so that the reported error does not depend on the thread count.
#include <exception>
#include <omp.h>
#include <string>
#include <vector>

#include "autograd/base/error.hpp"
#include "autograd/base/progress.hpp"

namespace mg::data {

// f(k) for k in [0, n). threads 0: OpenMP's default. what(k) names item k in error messages.
template <typename F>
void for_each_item(int n, int threads, Progress& progress, const std::string& unit, F&& f) {
  std::vector<std::string> errors(static_cast<size_t>(n > 0 ? n : 0));
  int done = 0;
#pragma omp parallel for schedule(static, 1) num_threads(threads > 0 ? threads : omp_get_max_threads())
  for (int k = 0; k < n; ++k) {
    try {
      f(k);
    } catch (const std::exception& e) { errors[size_t(k)] = e.what(); }
#pragma omp critical(mg_data_progress)
    {
      ++done;
      progress.update(double(done) / n, msg(unit, " ", done, "/", n));
    }
  }
  for (auto& e : errors)
    if (!e.empty()) throw Error(e);
}

}  // namespace mg::data
