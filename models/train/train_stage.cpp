#include "models/train/train_stage.hpp"

#include <algorithm>
#include <cmath>

#include "models/train/rank_step.hpp"

namespace mg::model {

StageSamples stage_samples(const data::PreparedData& prep, const std::vector<int>& validation_ids, bool augmented,
                           const std::vector<int>& validation_expressions) {
  StageSamples s;
  for (int k : prep.train_meshes()) {
    const bool val =
        std::binary_search(validation_ids.begin(), validation_ids.end(), prep.mesh_identity(k)) ||
        std::binary_search(validation_expressions.begin(), validation_expressions.end(), prep.mesh_expression(k));
    (val ? s.validation : s.train).push_back({false, k});
  }
  if (augmented)
    for (int n = 0; n < prep.augmented(); ++n) s.train.push_back({true, n});
  return s;
}

std::vector<Sample> with_augmented_expressions(std::vector<Sample> samples, ag::Rng& rng, bool own_offset) {
  std::vector<int> meshes;
  for (const Sample& s : samples)
    if (!s.augmented) meshes.push_back(s.index);
  if (meshes.empty()) throw Error("augmented expressions: the stage has no training mesh to take an expression from");
  for (Sample& s : samples)
    if (s.augmented) {
      s.expression = meshes[size_t(rng.uniform() * double(meshes.size())) % meshes.size()];
      s.own_offset = own_offset;
    }
  return samples;
}

std::vector<size_t> epoch_order(size_t n, ag::Rng& rng) {
  std::vector<size_t> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = i;
  for (size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[size_t(rng.uniform() * double(i)) % i]);
  return v;
}

void pack_batch(const FeatureSource& src, const std::vector<Sample>& samples, const std::vector<size_t>& order,
                size_t first, size_t n, Batch<float>& b) {
  const int64_t V = src.vertices(), d = src.dim(), row = src.row();
  const ag::Shape shape{int64_t(n), V, d};
  if (b.G.shape() != shape) {  // allocated once per batch size, then reused
    b.G = ag::Tensor<float>(shape);
    b.G_id = ag::Tensor<float>(shape);
    b.G_exp = ag::Tensor<float>(shape);
  }
  std::vector<float> mean;  // Ḡ, read once when an augmented expression needs it
  for (size_t i = 0; i < n; ++i) {
    const Sample& s = samples[order[first + i]];
    float *g = b.G.data() + int64_t(i) * row, *gi = b.G_id.data() + int64_t(i) * row,
          *ge = b.G_exp.data() + int64_t(i) * row;
    if (s.augmented && s.own_offset) {  // a new identity with a training mesh's own offset: G_aug + G(k) − G_id(k)
      src.G_aug(s.index, gi);
      src.G(s.expression, g);
      src.G_id(s.expression, ge);
      for (int64_t v = 0; v < row; ++v) g[v] = gi[v] + (g[v] - ge[v]);
      src.G_exp(s.expression, ge);
    } else if (s.augmented && s.expression >= 0) {  // a new identity with a training expression: G_aug + G_exp − Ḡ
      src.G_aug(s.index, gi);
      src.G_exp(s.expression, ge);
      if (mean.empty()) {
        mean.resize(size_t(row));
        src.G_mean(mean.data());
      }
      for (int64_t v = 0; v < row; ++v) g[v] = gi[v] + (ge[v] - mean[size_t(v)]);
    } else if (s.augmented) {  // a new neutral identity: its own M_id; its expression (neutral) on the mean face is Ḡ
      src.G_aug(s.index, g);
      std::copy(g, g + row, gi);
      src.G_mean(ge);
    } else {
      src.G(s.index, g);
      src.G_id(s.index, gi);
      src.G_exp(s.index, ge);
    }
  }
}

ag::Tensor<float> mean_face_batch(const FeatureSource& src, int64_t n) {
  ag::Tensor<float> m({n, int64_t(src.vertices()), int64_t(src.dim())});
  src.G_mean(m.data());
  for (int64_t i = 1; i < n; ++i) std::copy(m.data(), m.data() + src.row(), m.data() + i * src.row());
  return m;
}

namespace {

// Sums of |a - b| and |a - b| * scale over a batch (double accumulators, fixed order).
struct L1Sum {
  double plain = 0, units = 0;
  void add(const ag::Tensor<float>& a, const ag::Tensor<float>& b, const std::vector<float>& scale) {
    const int64_t n = a.numel(), row = int64_t(scale.size());
    for (int64_t i = 0; i < n; ++i) {
      const double e = std::abs(double(a[i]) - double(b[i]));
      plain += e;
      units += e * double(scale[size_t(i % row)]);
    }
  }
};

}  // namespace

std::map<std::string, double> validation_terms(const DrNet<float>& net, Stage stage, const FeatureSource& src,
                                               const std::vector<Sample>& samples, int batch, nn::dist::Comm& comm) {
  const std::vector<float> scale = src.normalisation().scale();
  // The terms a stage validates on, in a fixed order that every rank shares.
  const bool dis = stage == Stage::E2E;
  const std::vector<std::pair<const char*, bool>> used = {
      {"L_dis", dis},
      {"L_exp", stage == Stage::Exp || stage == Stage::E2E},
      {"L_id", stage == Stage::Id || stage == Stage::E2E},
      {"L_rec", stage == Stage::AE || stage == Stage::Fusion || stage == Stage::E2E}};
  std::map<std::string, L1Sum> sums;
  // The vertex term (docs/model.md "Vertex loss"): Σ over the stage's terms of their mean |Δp|.
  const double vertex_w = net.vertex_weight(stage);
  double vertex_sum = 0, vertex_count = 0;
  if (vertex_w > 0 && !net.positions())
    throw Error(msg("validation of stage ", stage_name(stage), ": vertex_loss needs the map to vertex positions"));
  // One of the stage's L1 terms, and with the vertex loss on also its vertex twin.
  auto add = [&](const char* name, const ag::Tensor<float>& pred, const ag::Tensor<float>& target) {
    sums[name].add(pred, target, scale);
    if (vertex_w == 0) return;
    const ag::Tensor<float> p_pred = (*net.positions())(pred), p_target = (*net.positions())(target);
    for (int64_t i = 0; i < p_pred.numel(); ++i) vertex_sum += std::abs(double(p_pred[i]) - double(p_target[i]));
  };
  const Part part = rank_part(samples.size(), comm.rank(), comm.size());
  std::vector<size_t> order(samples.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  Batch<float> b;
  double count = 0;
  for (size_t first = part.begin; first < part.begin + part.count; first += size_t(batch)) {
    const size_t n = std::min(size_t(batch), part.begin + part.count - first);
    pack_batch(src, samples, order, first, n, b);
    auto mean = mean_face_batch(src, int64_t(n));
    auto p = net.predict(b.G, mean, dis);
    if (stage == Stage::AE || stage == Stage::Fusion || stage == Stage::E2E) add("L_rec", p.G_hat, b.G);
    if (stage == Stage::Id || stage == Stage::E2E) add("L_id", p.G_id_hat, b.G_id);
    if (stage == Stage::Exp || stage == Stage::E2E) add("L_exp", p.G_exp_hat, b.G_exp);
    if (dis) {
      sums["L_dis"].add(p.dis_exp, mean, scale);  // both halves of eq. (5), each a mean over elements
      sums["L_dis"].add(p.dis_id, mean, scale);
    }
    if (vertex_w > 0) vertex_count += double(n) * double(src.vertices()) * 3.0;
    count += double(b.G.numel());
  }
  // Every rank's sums, added in rank order (on one process: this rank's, unchanged).
  std::vector<double> mine;
  for (auto& [name, on] : used) mine.insert(mine.end(), {sums[name].plain, sums[name].units});
  mine.insert(mine.end(), {vertex_sum, vertex_count});
  mine.push_back(count);
  const std::vector<double> all = comm.allgather(mine);
  std::vector<double> total(mine.size(), 0.0);
  for (int r = 0; r < comm.size(); ++r)
    for (size_t i = 0; i < mine.size(); ++i) total[i] += all[size_t(r) * mine.size() + i];
  std::map<std::string, double> out;
  double objective = 0;
  count = total.back();
  for (size_t k = 0; k < used.size(); ++k) {
    if (!used[k].second) continue;
    const std::string name = used[k].first;
    const double plain = total[2 * k], units = total[2 * k + 1];
    out[name] = plain / count;
    out[name + "_units"] = units / count;
    objective += (net.loss_scaled() ? units : plain) / count;
  }
  const size_t v = 2 * used.size();
  if (vertex_w > 0 && total[v + 1] > 0) {
    out["L_vertices"] = total[v] / total[v + 1];
    objective += vertex_w * out["L_vertices"];
  }
  out["objective"] = objective;
  return out;
}

}  // namespace mg::model
