// The one instantiation of cheb_conv for float (see the extern declarations in cheb_conv.hpp);
// double's is in cheb_conv_double.cpp, so that the two, the heaviest files of the build, compile
// in parallel.
#include "layers/cheb_conv.hpp"

namespace mg::nn {

template Var<float> cheb_conv<float>(const std::shared_ptr<const ChebGraph<float>>&, const Var<float>&,
                                     const Var<float>&, const Var<float>&, BiasKind, ChebOrder, const float*);

}  // namespace mg::nn
