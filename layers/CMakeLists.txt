# ChebConv kernels, Linear, activations, losses, Adam, checkpoints.
meshgrad_add_layer(layers DEPS meshgrad_autograd)
target_sources(meshgrad_layers PRIVATE ${MESHGRAD_REVISION_CPP})
add_dependencies(meshgrad_layers meshgrad_revision)
