// A layering violation the check must find: the mesh layer reaching into the application layer.
#include "mesh/types.hpp"
#include "models/net/dr_net.hpp"
