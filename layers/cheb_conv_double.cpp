// The one instantiation of cheb_conv for double (see the extern declarations in cheb_conv.hpp and
// cheb_conv.cpp for float's).
#include "layers/cheb_conv.hpp"

namespace mg::nn {

template Var<double> cheb_conv<double>(const std::shared_ptr<const ChebGraph<double>>&, const Var<double>&,
                                       const Var<double>&, const Var<double>&, BiasKind, ChebOrder, const double*);

}  // namespace mg::nn
