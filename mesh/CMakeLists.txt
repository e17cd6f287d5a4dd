# Geometry: OpenMesh I/O, graph + Laplacians, DR, alignment, deformation transfer, metrics, renderer.
# Links layers for safetensors (the sampling hierarchy's file, sampling.cpp), and through it autograd
# for the shared base (errors, CSR, .npy, atomic writes).
meshgrad_add_layer(mesh DEPS meshgrad_layers OpenMeshCore OpenMeshTools)
get_target_property(mesh_type meshgrad_mesh TYPE)
if(mesh_type STREQUAL STATIC_LIBRARY)
  target_include_directories(meshgrad_mesh PRIVATE ${MESHGRAD_STB_INCLUDE_DIR})  # stb is used in .cpp only
endif()
