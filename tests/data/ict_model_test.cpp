// The embedded ICT face model loader: shapes, names, and errors that name the file.
#include <doctest/doctest.h>

#include "data_test_util.hpp"
#include "autograd/base/error.hpp"
#include "autograd/base/npy.hpp"
#include "models/data/expression_recipes.hpp"
#include "models/data/ict_model.hpp"

using namespace mg;

namespace {}

TEST_CASE("ICT model: 9409 vertices, 100 identity modes, 53 blendshapes, named, every recipe resolves") {
  auto m = data::load_ict_model(test::kIct);
  CHECK(m.neutral.V.rows() == 9409);
  CHECK(m.neutral.F.rows() == 18460);
  CHECK(m.identity.size() == 100);
  CHECK(m.expression.size() == 53);
  CHECK(m.expression_names[size_t(m.expression_index("jawOpen"))] == "jawOpen");
  CHECK_THROWS_WITH_AS(m.expression_index("smirk"), doctest::Contains("smirk"), mg::Error);
  // Centimetres: the face is ~18 cm wide; jawOpen moves the chin by centimetres, not metres.
  double width = m.neutral.V.col(0).maxCoeff() - m.neutral.V.col(0).minCoeff();
  CHECK(width == doctest::Approx(18.39).epsilon(0.01));
  double jaw = m.expression[size_t(m.expression_index("jawOpen"))].rowwise().norm().maxCoeff();
  CHECK(jaw > 0.5);
  CHECK(jaw < 5.0);
  auto recipes = data::make_recipes(m, 25, 3);  // 20 fixed + 5 drawn
  CHECK(recipes.size() == 25);
  CHECK(recipes[0].name == "jaw_open");
  CHECK(recipes[24].name == "random_24");
  CHECK(data::make_recipes(m, 25, 3)[24].shapes[0].name == recipes[24].shapes[0].name);
  for (auto& r : recipes) {
    CHECK(r.shapes.size() >= 1);
    CHECK(r.shapes.size() <= 3);
    CHECK(data::recipe_offset(m, r).norm() > 0);
  }
}

TEST_CASE("ICT model: inconsistent files give errors naming the file") {
  auto dir = test::scratch_dir("ict-bad");
  for (auto f : {"neutral.obj", "identity.npy", "meta.json"}) test::fs::copy(test::kIct + "/" + f, dir + "/" + f);
  std::vector<float> few(2 * 9409 * 3, 0.f), short_v(53 * 100 * 3, 0.f);
  write_npy(dir + "/expression.npy", {2, 9409, 3}, few.data());
  CHECK_THROWS_WITH_AS(data::load_ict_model(dir), doctest::Contains("meta.json: 'expression_names' has 53 names"),
                       mg::Error);
  write_npy(dir + "/expression.npy", {53, 100, 3}, short_v.data());
  CHECK_THROWS_WITH_AS(data::load_ict_model(dir), doctest::Contains("expression.npy"), mg::Error);
  CHECK_THROWS_WITH_AS(data::load_ict_model(dir + "/nope"), doctest::Contains("nope"), mg::Error);
}
