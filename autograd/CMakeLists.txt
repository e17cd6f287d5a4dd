# Tensor, tape, reverse-mode ops, gradient checking, and the small I/O every layer above uses.
meshgrad_add_layer(autograd DEPS Eigen3::Eigen OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json)
