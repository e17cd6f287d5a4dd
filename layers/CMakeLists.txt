# ChebConv kernels, mesh pooling, Linear, activations, losses, optimisers, checkpoints; dist/: data parallelism over MPI.
meshgrad_add_layer(layers DEPS meshgrad_autograd)
if(MESHGRAD_HAVE_MPI)
  # PRIVATE: no header of ours includes mpi.h, so only the link (and the installed config) needs MPI.
  target_link_libraries(meshgrad_layers PRIVATE MPI::MPI_CXX)
  target_compile_definitions(meshgrad_layers PRIVATE MESHGRAD_HAVE_MPI=1)
endif()
