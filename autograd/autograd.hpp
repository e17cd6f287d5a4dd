#pragma once
// The whole engine: Tensor, the tape (Var, parameter, record, backward, NoGrad), Rng, the ops,
// gradcheck. Everything is in namespace mg::ag and templated on the scalar type.
#include "autograd/base/error.hpp"
#include "autograd/gradcheck.hpp"
#include "autograd/ops_elementwise.hpp"
#include "autograd/ops_linalg.hpp"
#include "autograd/ops_loss.hpp"
#include "autograd/ops_shape.hpp"
#include "autograd/parallel.hpp"
#include "autograd/rng.hpp"
#include "autograd/tape.hpp"
#include "autograd/tensor.hpp"
