# ChebConv kernels, Linear, activations, losses, Adam, checkpoints.
meshgrad_add_layer(layers DEPS meshgrad_autograd)
