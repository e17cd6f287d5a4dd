#pragma once
// Adam under its own name: the optimiser of layers/optimizer.hpp (which holds both update rules,
// Adam and SGD with momentum, over the same bookkeeping) with its default rule. Code written for
// Adam before SGD existed keeps its names and its bits.
#include "layers/optimizer.hpp"

namespace mg::nn {

template <typename T>
using Adam = Optimizer<T>;
using AdamConfig = OptimizerConfig;

}  // namespace mg::nn
