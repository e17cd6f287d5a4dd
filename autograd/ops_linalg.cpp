// The one instantiation of the matrix products and the bias add for each scalar type (see the
// extern declarations at the end of ops_linalg.hpp).
#include "autograd/ops_linalg.hpp"

namespace mg::ag {

template Var<float> matmul<float>(const Var<float>&, const Var<float>&);
template Var<float> bmm<float>(const Var<float>&, const Var<float>&);
template Var<float> add_bias<float>(const Var<float>&, const Var<float>&);
template Var<double> matmul<double>(const Var<double>&, const Var<double>&);
template Var<double> bmm<double>(const Var<double>&, const Var<double>&);
template Var<double> add_bias<double>(const Var<double>&, const Var<double>&);

}  // namespace mg::ag
