// The one instantiation of cheb_conv for each scalar type (see the extern declarations in
// cheb_conv.hpp).
#include "layers/cheb_conv.hpp"

namespace mg::nn {

template Var<float> cheb_conv<float>(const std::shared_ptr<const ChebGraph<float>>&, const Var<float>&,
                                     const Var<float>&, const Var<float>&, BiasKind, ChebOrder, const float*);
template Var<double> cheb_conv<double>(const std::shared_ptr<const ChebGraph<double>>&, const Var<double>&,
                                       const Var<double>&, const Var<double>&, BiasKind, ChebOrder, const double*);

}  // namespace mg::nn
