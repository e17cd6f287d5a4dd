#include "models/data/augment.hpp"

#include <unistd.h>

#include <cmath>

#include "autograd/base/error.hpp"
#include "models/data/data_rng.hpp"

namespace mg::data {

void check_augmentation_memory(int64_t count, int64_t vertices, int m, const std::string& what) {
  const double bytes = double(count) * (double(vertices) * 9.0 * 4.0 + double(m) * (4.0 + 8.0));
  const double memory = double(::sysconf(_SC_PHYS_PAGES)) * double(::sysconf(_SC_PAGE_SIZE));
  if (memory > 0 && bytes > memory)
    throw UsageError(msg(what, " ", count, " needs ", bytes / 1e9, " GB (", bytes, " bytes: ", count, " x ", vertices,
                         " vertices x 9 float32 features), more than this machine's ", memory / 1e9, " GB of memory"));
}

std::vector<double> polar_to_cartesian(double r, const std::vector<double>& theta) {
  const size_t m = theta.size() + 1;
  std::vector<double> a(m);
  double sin_prod = 1.0;  // Π_{l<k} sin θ_l
  for (size_t k = 0; k + 1 < m; ++k) {
    a[k] = r * sin_prod * std::cos(theta[k]);
    sin_prod *= std::sin(theta[k]);
  }
  a[m - 1] = r * sin_prod;
  return a;
}

AugmentDraw draw_augmentation(uint64_t seed, uint64_t n, const std::vector<int>& candidates, int m, bool signed_) {
  if (m < 1 || m > int(candidates.size()))
    throw Error(msg("augmentation: m = ", m, " identities requested from ", candidates.size(), " candidates"));
  auto rng = DataRng::stream(seed, Stream::Augment, n);
  std::vector<int> pool = candidates;
  AugmentDraw d;
  for (int k = 0; k < m; ++k) {  // partial Fisher–Yates: m distinct identities
    size_t pick = size_t(k) + size_t(rng.below(pool.size() - size_t(k)));
    std::swap(pool[size_t(k)], pool[pick]);
    d.sources.push_back(pool[size_t(k)]);
  }
  d.r = rng.uniform(0.5, 1.2);
  std::vector<double> theta(size_t(m - 1));
  for (auto& t : theta) t = rng.uniform(0.0, M_PI / 2);
  d.coefficients = polar_to_cartesian(d.r, theta);
  // With every a_k ≥ 0 the draws fill the positive cone of m identities' deviations from the mean;
  // a random sign per a_k fills the whole span around the mean, where unseen identities lie.
  if (signed_)
    for (auto& a : d.coefficients)
      if (rng.below(2) == 1) a = -a;
  return d;
}

mesh::Features augment_identity(const AugmentDraw& draw, const std::vector<mesh::Features>& dr_of,
                                const mesh::DrReference& ref, const mesh::DrDecoder& decoder, mesh::Vertices* decoded) {
  // Paper §3.4: new DR = Σ_k a_k DR_k (a bootstrap of m training identities).
  mesh::Features g = mesh::Features::Zero(ref.n_vertices(), mesh::kDrDims);
  for (size_t k = 0; k < draw.sources.size(); ++k) g += draw.coefficients[k] * dr_of[size_t(draw.sources[k])];
  mesh::Vertices v = decoder.decode(g);
  if (!v.allFinite()) throw Error("augmentation: the interpolated DR decoded to a mesh with non-finite positions");
  mesh::Features out = mesh::dr_encode(ref, v);
  if (decoded) *decoded = std::move(v);
  return out;
}

}  // namespace mg::data
