# Tensor, tape, reverse-mode ops, gradient checking; base/ holds what every layer above uses and is
# not autodiff (errors, atomic writes, .npy, CSR, progress, JSON fields, the build's revision).
meshgrad_add_layer(autograd DEPS Eigen3::Eigen OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json)
target_sources(meshgrad_autograd PRIVATE ${MESHGRAD_REVISION_CPP})
add_dependencies(meshgrad_autograd meshgrad_revision)
if(MESHGRAD_BLAS)
  target_include_directories(meshgrad_autograd PUBLIC $<BUILD_INTERFACE:${MESHGRAD_OPENBLAS_INCLUDE_DIR}>
                                                      $<INSTALL_INTERFACE:${MESHGRAD_OPENBLAS_INCLUDE_DIR}>)
  target_link_libraries(meshgrad_autograd PUBLIC ${MESHGRAD_OPENBLAS_LIBRARY})
  target_compile_definitions(meshgrad_autograd PUBLIC MESHGRAD_OPENBLAS=1)
endif()
