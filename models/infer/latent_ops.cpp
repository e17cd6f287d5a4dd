#include "models/infer/latent_ops.hpp"

#include <cmath>

namespace mg::model {

mesh::Vertices transfer_expression(const TrainedModel& m, const mesh::Vertices& source, const mesh::Vertices& target) {
  auto codes = m.encode(std::vector<mesh::Vertices>{source, target});
  Codes c;
  c.z_id = codes[1].z_id;    // identity of B
  c.z_exp = codes[0].z_exp;  // expression of A
  return m.decode(c);
}

std::vector<double> interpolation_steps(double step) {
  if (!(step > 0 && step <= 1)) throw UsageError(msg("interpolation step ", step, " is not in (0, 1]"));
  std::vector<double> t;
  const int n = int(std::ceil(1.0 / step - 1e-9));
  for (int k = 0; k < n; ++k) t.push_back(k * step);
  t.push_back(1.0);
  return t;
}

namespace {
std::vector<float> lerp(const std::vector<float>& a, const std::vector<float>& b, double t) {
  std::vector<float> out(a.size());
  for (size_t i = 0; i < a.size(); ++i) out[i] = float((1 - t) * double(a[i]) + t * double(b[i]));
  return out;
}
}  // namespace

std::vector<InterpolationCell> interpolate(const TrainedModel& m, const mesh::Vertices& A, const mesh::Vertices& B,
                                           double step) {
  if (m.net().is_autoencoder())
    throw UsageError("interpolate: an autoencoder has no separate identity and expression codes");
  auto codes = m.encode(std::vector<mesh::Vertices>{A, B});
  const auto t = interpolation_steps(step);
  std::vector<InterpolationCell> cells;
  for (size_t i = 0; i < t.size(); ++i)
    for (size_t j = 0; j < t.size(); ++j) {
      Codes c{lerp(codes[0].z_id, codes[1].z_id, t[i]), lerp(codes[0].z_exp, codes[1].z_exp, t[j])};
      cells.push_back({int(i), int(j), t[i], t[j], m.decode(c)});
    }
  return cells;
}

nlohmann::json codes_to_json(const Codes& c) { return {{"z_id", c.z_id}, {"z_exp", c.z_exp}}; }

Codes codes_from_json(const nlohmann::json& j, const std::string& file) {
  Codes c;
  auto read = [&](const char* key, std::vector<float>& out) {
    if (!j.is_object() || !j.contains(key)) throw Error(msg(file, ": missing key '", key, "'"));
    const auto& a = j.at(key);
    if (!a.is_array()) throw Error(msg(file, ": '", key, "' is not an array of numbers"));
    for (size_t i = 0; i < a.size(); ++i) {
      if (!a[i].is_number()) throw Error(msg(file, ": ", key, "[", i, "] is not a number"));
      out.push_back(a[i].get<float>());
    }
  };
  read("z_id", c.z_id);
  read("z_exp", c.z_exp);
  return c;
}

}  // namespace mg::model
