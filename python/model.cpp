// meshgrad.TrainedModel: a trained run directory (models/infer/trained_model.hpp, models/infer/latent_ops.hpp).
#include <memory>
#include <mutex>

#include "models/infer/latent_ops.hpp"
#include "models/net/model_config.hpp"
#include "models/infer/trained_model.hpp"
#include "python/common.hpp"

namespace mgpy {
namespace {

using mg::model::Codes;
using mg::model::TrainedModel;

// Calls into one model are serialised (the network's inference buffers are not meant to be shared);
// the GIL is released meanwhile, so other Python threads run.
class PyModel {
 public:
  PyModel(const std::string& run, const std::string& checkpoint) {
    py::gil_scoped_release nogil;
    m_ = std::make_shared<TrainedModel>(TrainedModel::open(run, checkpoint));
  }

  py::ssize_t n() const { return m_->vertices(); }
  int li() const { return m_->net().latent_id(); }
  int le() const { return m_->net().latent_exp(); }

  py::tuple encode(const py::handle& obj) const {
    auto [a, batch] = geometry(obj, "TrainedModel.encode: V", n(), 3, true);
    const py::ssize_t B = batch ? batch : 1, V = n();
    std::vector<mg::mesh::Vertices> meshes;
    for (py::ssize_t b = 0; b < B; ++b) meshes.push_back(copy_rows<mg::mesh::Vertices>(a.data() + b * V * 3, V, 3));
    std::vector<Codes> codes;
    {
      py::gil_scoped_release nogil;
      std::lock_guard<std::mutex> lock(mu_);
      codes = m_->encode(meshes);
    }
    if (!batch) return py::make_tuple(own_vector(std::move(codes[0].z_id)), own_vector(std::move(codes[0].z_exp)));
    py::array_t<float> zi({B, py::ssize_t(li())}), ze({B, py::ssize_t(le())});
    for (py::ssize_t b = 0; b < B; ++b) {
      std::copy(codes[size_t(b)].z_id.begin(), codes[size_t(b)].z_id.end(), zi.mutable_data() + b * li());
      std::copy(codes[size_t(b)].z_exp.begin(), codes[size_t(b)].z_exp.end(), ze.mutable_data() + b * le());
    }
    return py::make_tuple(zi, ze);
  }

  enum class Part { full, identity, expression };

  // decode, decode_identity, decode_expression.
  template <Part part>
  py::array decode(const py::handle& z_id, const py::handle& z_exp) const {
    const std::string w = std::string("TrainedModel.") + (part == Part::full       ? "decode"
                                                          : part == Part::identity ? "decode_identity"
                                                                                   : "decode_expression");
    auto zi = as_array<float>(z_id, w + ": z_id", code_shape(li()));
    auto ze = as_array<float>(z_exp, w + ": z_exp", code_shape(le()));
    const bool batch = zi.ndim() == 2;
    if (!((zi.ndim() == 1 || zi.ndim() == 2) && zi.shape(zi.ndim() - 1) == li()))
      throw mg::UsageError(mg::msg(w, ": z_id has shape ", shape_of(zi), ", expected ", code_shape(li())));
    if (!(ze.ndim() == zi.ndim() && ze.shape(ze.ndim() - 1) == le() && (!batch || ze.shape(0) == zi.shape(0))))
      throw mg::UsageError(mg::msg(w, ": z_exp has shape ", shape_of(ze), ", expected ",
                                   batch ? "(" + std::to_string(zi.shape(0)) + ", " + std::to_string(le()) + ")"
                                         : "(" + std::to_string(le()) + ",)",
                                   " to go with z_id of shape ", shape_of(zi)));
    const py::ssize_t B = batch ? zi.shape(0) : 1, V = n();
    std::vector<Codes> codes(static_cast<size_t>(B));
    for (py::ssize_t b = 0; b < B; ++b) {
      codes[size_t(b)].z_id.assign(zi.data() + b * li(), zi.data() + (b + 1) * li());
      codes[size_t(b)].z_exp.assign(ze.data() + b * le(), ze.data() + (b + 1) * le());
    }
    auto run = [&](const Codes& c) {
      return part == Part::full       ? m_->decode(c)
             : part == Part::identity ? m_->decode_identity(c)
                                      : m_->decode_expression(c);
    };
    if (!batch) {
      mg::mesh::Vertices out;
      {
        py::gil_scoped_release nogil;
        std::lock_guard<std::mutex> lock(mu_);
        out = run(codes[0]);
      }
      return own_vertices(std::move(out));
    }
    py::array_t<double> out({B, V, py::ssize_t(3)});
    double* dst = out.mutable_data();
    {
      py::gil_scoped_release nogil;
      std::lock_guard<std::mutex> lock(mu_);
      for (py::ssize_t b = 0; b < B; ++b) {
        mg::mesh::Vertices r = run(codes[size_t(b)]);
        std::memcpy(dst + b * V * 3, r.data(), sizeof(double) * size_t(V * 3));
      }
    }
    return out;
  }

  py::array transfer(const py::handle& source, const py::handle& target) const {
    mg::mesh::Vertices s = vertices(source, "TrainedModel.transfer: source_V", n());
    mg::mesh::Vertices t = vertices(target, "TrainedModel.transfer: target_V", n());
    mg::mesh::Vertices out;
    {
      py::gil_scoped_release nogil;
      std::lock_guard<std::mutex> lock(mu_);
      out = mg::model::transfer_expression(*m_, s, t);
    }
    return own_vertices(std::move(out));
  }

  py::list interpolate(const py::handle& A, const py::handle& B, double step) const {
    mg::mesh::Vertices a = vertices(A, "TrainedModel.interpolate: A", n());
    mg::mesh::Vertices b = vertices(B, "TrainedModel.interpolate: B", n());
    if (!(step > 0 && step <= 1))
      throw mg::UsageError(
          mg::msg("TrainedModel.interpolate: step ", step, " is out of range (expected 0 < step <= 1)"));
    std::vector<mg::model::InterpolationCell> cells;
    {
      py::gil_scoped_release nogil;
      std::lock_guard<std::mutex> lock(mu_);
      cells = mg::model::interpolate(*m_, a, b, step);
    }
    py::list out;
    for (auto& c : cells) {
      py::dict d;
      d["i"] = c.i;
      d["j"] = c.j;
      d["t_id"] = c.t_id;
      d["t_exp"] = c.t_exp;
      d["V"] = own_vertices(std::move(c.V));
      out.append(d);
    }
    return out;
  }

  py::array reference() const {
    mg::mesh::Vertices V = m_->reference();
    return own_vertices(std::move(V));
  }
  py::array faces() const {
    mg::mesh::Faces F = m_->faces();
    const py::ssize_t nf = F.rows();
    return own(std::move(F), {nf, 3});
  }
  py::object config() const {
    return py::module_::import("json").attr("loads")(mg::model::to_json(m_->config()).dump());
  }

 private:
  static std::string code_shape(int k) { return "(" + std::to_string(k) + ",) or (B, " + std::to_string(k) + ")"; }

  std::shared_ptr<TrainedModel> m_;
  mutable std::mutex mu_;
};

}  // namespace

void bind_model(py::module_& m) {
  py::class_<PyModel>(m, "TrainedModel",
                      "A trained run directory (`meshgrad train --out RUN`) opened for use; meshes in millimetres.\n\n"
                      "TrainedModel(run_dir, checkpoint=''): loads RUN/final.safetensors, or the named file\n"
                      "inside RUN (e.g. 'id/best.safetensors'). Meshes are float64 (#V, 3) with the run's\n"
                      "reference topology; codes are float32, z_id (latent_id,) and z_exp (latent_exp,).\n"
                      "Raises meshgrad.Error naming the file on a missing or bad run.")
      .def(py::init<const std::string&, const std::string&>(), py::arg("run_dir"), py::arg("checkpoint") = "")
      .def("encode", &PyModel::encode, py::arg("V"),
           "encode(V) -> (z_id, z_exp)\n\n"
           "The codes of a mesh, the encoders' mu (as `meshgrad encode`): V (#V, 3) -> float32 (latent_id,),\n"
           "(latent_exp,); batched (B, #V, 3) -> (B, latent_id), (B, latent_exp).")
      .def("decode", &PyModel::decode<PyModel::Part::full>, py::arg("z_id"), py::arg("z_exp"),
           "decode(z_id, z_exp) -> V\n\n"
           "The mesh of two codes, through the fusion network (or G_bar + D_id + D_exp without it) and DR\n"
           "decode (as `meshgrad decode`): (latent_id,), (latent_exp,) -> (#V, 3); batched (B, k) -> (B, #V, 3).")
      .def(
          "decode_identity", &PyModel::decode<PyModel::Part::identity>, py::arg("z_id"), py::arg("z_exp"),
          "decode_identity(z_id, z_exp) -> V\n\nThe identity mesh M_id: the identity decoder's output alone (z_exp is not used).")
      .def(
          "decode_expression", &PyModel::decode<PyModel::Part::expression>, py::arg("z_id"), py::arg("z_exp"),
          "decode_expression(z_id, z_exp) -> V\n\nThe expression mesh M_exp: the expression decoder's output alone (z_id is not used).")
      .def("transfer", &PyModel::transfer, py::arg("source_V"), py::arg("target_V"),
           "transfer(source_V, target_V) -> V\n\n"
           "Expression transfer (paper §5.1, `meshgrad transfer`): the expression code of source_V with the\n"
           "identity code of target_V, decoded. Both (#V, 3); returns (#V, 3).")
      .def("interpolate", &PyModel::interpolate, py::arg("A"), py::arg("B"), py::arg("step") = 0.25,
           "interpolate(A, B, step=0.25) -> list[dict]\n\n"
           "Latent interpolation (paper §5.2, `meshgrad interpolate`): z_id and z_exp interpolated separately\n"
           "from mesh A (t = 0) to mesh B (t = 1) in steps of step (0 < step <= 1; 1 always included).\n"
           "One dict per cell: i, j (grid indices), t_id, t_exp, V (#V, 3).")
      .def_property_readonly("reference", &PyModel::reference,
                             "The run's reference mesh positions, (#V, 3) float64 (a copy).")
      .def_property_readonly("faces", &PyModel::faces, "The run's faces, (#F, 3) int32 (a copy).")
      .def_property_readonly("n_vertices", &PyModel::n, "Number of vertices #V of the run's topology.")
      .def_property_readonly("latent_id", &PyModel::li, "Size of z_id.")
      .def_property_readonly("latent_exp", &PyModel::le, "Size of z_exp (0 for an autoencoder run).")
      .def_property_readonly("config", &PyModel::config,
                             "The run's resolved configuration (RUN/config.json) as a dict.")
      .def("__repr__", [](const PyModel& p) {
        return mg::msg("TrainedModel(n_vertices=", p.n(), ", latent_id=", p.li(), ", latent_exp=", p.le(), ")");
      });
}

}  // namespace mgpy
