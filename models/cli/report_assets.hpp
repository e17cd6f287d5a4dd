#pragma once
// report.html's resources compiled into the CLI (cmake/ThreeJs.cmake generates the definition):
// the page template and three.js. Null when the build had no npm to fetch three.js.
#include "models/eval/evaluate.hpp"

namespace mg::cli {

const mg::eval::HtmlAssets* report_assets();

}  // namespace mg::cli
