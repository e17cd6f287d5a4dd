# Finds every dependency and, when one is missing, names the Debian package that provides it.
function(meshgrad_require pkg debian)
  find_package(${pkg} ${ARGN} QUIET)
  if(NOT ${pkg}_FOUND)
    message(FATAL_ERROR "meshgrad: ${pkg} not found. Install the Debian package '${debian}' "
                        "(or run scripts/install-deps.sh).")
  endif()
endfunction()

meshgrad_require(Eigen3 libeigen3-dev 3.4 NO_MODULE)
meshgrad_require(OpenMP "g++ (libgomp)")
meshgrad_require(OpenMesh libopenmesh-dev)
meshgrad_require(nlohmann_json nlohmann-json3-dev 3.10)
find_path(MESHGRAD_STB_INCLUDE_DIR stb/stb_image_write.h)
if(NOT MESHGRAD_STB_INCLUDE_DIR)
  message(FATAL_ERROR "meshgrad: stb/stb_image_write.h not found. Install the Debian package 'libstb-dev' "
                      "(or run scripts/install-deps.sh).")
endif()
if(MESHGRAD_BUILD_TESTS)
  meshgrad_require(doctest doctest-dev)
endif()

# OpenBLAS (its OpenMP build, which shares libgomp's threads with ours) runs the dense products of
# ag::gemm; MESHGRAD_BLAS=OFF keeps Eigen's own GEMM (autograd/gemm.hpp says why we prefer it).
if(MESHGRAD_BLAS)
  find_path(MESHGRAD_OPENBLAS_INCLUDE_DIR cblas.h PATHS /usr/include/x86_64-linux-gnu/openblas-openmp
            /usr/include/openblas NO_DEFAULT_PATH)
  find_library(MESHGRAD_OPENBLAS_LIBRARY openblas PATHS /usr/lib/x86_64-linux-gnu/openblas-openmp NO_DEFAULT_PATH)
  if(NOT MESHGRAD_OPENBLAS_INCLUDE_DIR OR NOT MESHGRAD_OPENBLAS_LIBRARY)
    message(FATAL_ERROR "meshgrad: OpenBLAS (OpenMP build) not found. Install the Debian package "
                        "'libopenblas-openmp-dev' (or run scripts/install-deps.sh), or configure with -DMESHGRAD_BLAS=OFF.")
  endif()
endif()

# MPI (OpenMPI from Debian: libopenmpi-dev, openmpi-bin) for data-parallel training; only
# layers/dist/comm.cpp includes mpi.h.
set(MESHGRAD_HAVE_MPI OFF)
if(NOT MESHGRAD_MPI STREQUAL "OFF")
  # The C API through the C++ compiler; OpenMPI's deprecated C++ bindings are not linked.
  set(MPI_CXX_SKIP_MPICXX ON)
  find_package(MPI COMPONENTS CXX QUIET)
  if(MPI_CXX_FOUND)
    set(MESHGRAD_HAVE_MPI ON)
  elseif(MESHGRAD_MPI STREQUAL "ON")
    message(FATAL_ERROR "meshgrad: MPI not found. Install the Debian packages 'libopenmpi-dev openmpi-bin' "
                        "(or run scripts/install-deps.sh), or configure with -DMESHGRAD_MPI=OFF.")
  endif()
endif()
message(STATUS "meshgrad: MPI data parallelism ${MESHGRAD_HAVE_MPI}")
