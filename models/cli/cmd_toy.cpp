// meshgrad toy: the autograd engine's demo, a small MLP fitted to y = sin(3x) + noise
// (models/train/toy_regression.hpp). Prints the falling loss; with --out writes report.md and loss.csv.
#include <cstdio>
#include <filesystem>
#include <string>

#include "autograd/base/atomic_file.hpp"
#include "autograd/base/error.hpp"
#include "autograd/base/progress.hpp"
#include "models/cli/args.hpp"
#include "models/train/toy_regression.hpp"

// A namespace of its own: the CLI is compiled as one unity file (models/CMakeLists.txt).
namespace cmd_toy {
namespace {

const char* kUsage = "usage: meshgrad toy [--out DIR] [--steps N] [--seed S] [--quiet]\n"
                     "Trains a 1 -> 32 -> 32 -> 1 tanh MLP on y = sin(3x) + N(0, 0.05^2), x ~ U[-1, 1] (256 points),\n"
                     "with full-batch Adam through meshgrad's autograd engine, and prints the falling loss.\n"
                     "  --out DIR    write DIR/report.md (loss at a few steps) and DIR/loss.csv (every step)\n"
                     "  --steps N    Adam steps, default 2000\n"
                     "  --seed S     data, noise and initial weights, default 1\n"
                     "  --quiet      no progress lines on stderr (the summary still goes to stdout)\n";

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

std::string report_md(const mg::model::ToyOptions& o, const mg::model::ToyResult& r) {
  std::string s = "# meshgrad toy regression\n\n";
  s += "A 1 -> " + std::to_string(o.hidden) + " -> " + std::to_string(o.hidden) +
       " -> 1 tanh MLP fitted to y = sin(3x) + N(0, " + fmt("%g", o.noise) + "^2) on " + std::to_string(o.samples) +
       " points, x ~ U[-1, 1], full-batch Adam (lr " + fmt("%g", o.lr) + "), seed " + std::to_string(o.seed) +
       ", float32, through meshgrad's autograd engine.\n\n";
  s += "| step | training MSE |\n|---:|---:|\n";
  for (int64_t step : {int64_t(0), int64_t(1), int64_t(10), int64_t(100), int64_t(1000), int64_t(10000)})
    if (step < o.steps) s += "| " + std::to_string(step) + " | " + fmt("%.6f", r.loss[size_t(step)]) + " |\n";
  s += "| " + std::to_string(o.steps) + " (final) | " + fmt("%.6f", r.final_loss) + " |\n\n";
  s += "Held-out MSE against noise-free sin(3x) on 201 grid points: untrained " + fmt("%.6f", r.test_mse_untrained) +
       ", trained " + fmt("%.6f", r.test_mse_trained) + " (the noise floor of the training loss is " +
       fmt("%.6f", o.noise * o.noise) + ").\n\nTraining took " + fmt("%.2f", r.seconds) +
       " s. Every step's loss: loss.csv.\n";
  return s;
}

int run(int argc, char** argv) {
  mg::cli::Args a(argc, argv, kUsage);
  if (a.help()) return 0;
  mg::model::ToyOptions o;
  const std::string out = a.get("--out", "");
  o.steps = a.get_int("--steps", o.steps, 1);
  o.seed = a.get_seed("--seed", 1);
  const bool quiet = a.flag("--quiet");
  a.finish();

  mg::Progress progress("toy", quiet);
  const int64_t every = o.steps >= 10 ? o.steps / 10 : 1;  // ten log lines over the run
  auto r = mg::model::train_toy(o, [&](int64_t step, double loss) {
    const std::string text =
        "step " + std::to_string(step + 1) + "/" + std::to_string(o.steps) + "  loss " + fmt("%.6f", loss);
    progress.update(double(step + 1) / double(o.steps), text);
    if ((step + 1) % every == 0 || step + 1 == o.steps) progress.finish_line(text);
  });

  if (!out.empty()) {
    std::filesystem::create_directories(out);
    std::string csv = "step,loss\n";
    for (size_t i = 0; i < r.loss.size(); ++i) csv += std::to_string(i) + "," + fmt("%.9g", r.loss[i]) + "\n";
    mg::write_file_atomic(out + "/loss.csv", csv);
    mg::write_file_atomic(out + "/report.md", report_md(o, r));
  }
  std::printf("toy: training MSE %.6f (step 0) -> %.6f after %lld steps in %.2fs; held-out MSE %.6f -> %.6f\n",
              r.loss.front(), r.final_loss, (long long)o.steps, r.seconds, r.test_mse_untrained, r.test_mse_trained);
  if (!out.empty()) std::printf("toy: wrote %s/report.md and %s/loss.csv\n", out.c_str(), out.c_str());
  return 0;
}

mg::cli::Command reg{"toy", "train a small MLP on a toy regression through the autograd engine", run};

}  // namespace
}  // namespace cmd_toy
