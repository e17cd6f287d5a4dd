cmake_minimum_required(VERSION 3.20)
project(meshgrad VERSION 0.1.0 LANGUAGES CXX)

# A folder is a layer and links only the layers below it (docs/architecture.md): autograd (base/
# at its bottom), layers, mesh, then models/ data, net, baselines, train, infer, eval and the CLI.
option(MESHGRAD_NATIVE "Compile our own code for this CPU (-march=native); not passed on to find_package users" ON)
option(MESHGRAD_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(MESHGRAD_BUILD_TESTS "Build the doctest suite" ON)
option(MESHGRAD_BLAS "Run dense products through OpenBLAS (libopenblas-openmp-dev) instead of Eigen's GEMM" ON)
option(MESHGRAD_BUILD_BENCH "Build the benchmarks in bench/ (needs libbenchmark-dev)" OFF)
# Data-parallel training under mpirun (docs/scale-out.md). Default: on when MPI is found; without
# it the library and CLI build as before and `meshgrad train` under mpirun says so and exits 2.
set(MESHGRAD_MPI AUTO CACHE STRING "Data-parallel training over MPI: AUTO (when found), ON (required) or OFF")
option(MESHGRAD_PYTHON "Build the Python module meshgrad (pybind11-dev, python3-dev; skipped when not found)" ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(MeshgradDeps)
include(MeshgradPch)
include(MeshgradLayer)

add_compile_options(-Wall -Wextra)
# No math function's errno is read anywhere. With errno semantics GCC guards every vectorised
# sqrt with a scalar fallback call, which slows Adam's update several times (bench/README.md,
# "No math errno"). sqrt stays correctly rounded, so no result changes.
add_compile_options(-fno-math-errno)
# Nothing reads the floating-point exception flags either. While GCC must keep them exact it may
# not evaluate both arms of a select like LeakyReLU's `v > 0 ? v : slope * v`, so without AVX-512's
# masked instructions such loops stay scalar and branchy (bench/README.md, "No trapping math").
# Values are unchanged (no reassociation; NaN and signed zeros intact).
add_compile_options(-fno-trapping-math)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # GCC 12 reports false "may be used uninitialized" inside Eigen's AVX-512 kernels.
  add_compile_options(-Wno-maybe-uninitialized)
endif()
# Checkpoints record the revision they were trained at: one generated source (autograd/base/build_revision.hpp),
# rewritten at each build when HEAD has moved. (As a compile definition on every file, each commit
# recompiled the whole tree after the next configure, and the revision went stale without one.)
set(MESHGRAD_REVISION_CPP ${PROJECT_BINARY_DIR}/generated/build_revision.cpp)
set(MESHGRAD_WRITE_REVISION ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUTPUT=${MESHGRAD_REVISION_CPP}
    -P ${PROJECT_SOURCE_DIR}/cmake/WriteRevision.cmake)
execute_process(COMMAND ${MESHGRAD_WRITE_REVISION})
add_custom_target(meshgrad_revision COMMAND ${MESHGRAD_WRITE_REVISION} BYPRODUCTS ${MESHGRAD_REVISION_CPP} VERBATIM)
# -march=native tunes the code this build compiles (libraries, CLI, tests, Python module, bench)
# for this CPU. It stays a flag of this build: no exported target passes it on, and a program that
# links the installed libraries may use any flags, since their ABI does not follow the instruction
# set (Eigen's alignment is fixed, cmake/MeshgradLayer.cmake). The installed libraries then need a
# CPU with this one's instruction set; -DMESHGRAD_NATIVE=OFF builds them for any x86-64.
if(MESHGRAD_NATIVE)
  add_compile_options(-march=native)
endif()
if(MESHGRAD_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

add_subdirectory(autograd)
add_subdirectory(layers)
add_subdirectory(mesh)
add_subdirectory(models)
include(MeshgradPython)  # python/: the module meshgrad (pybind11), when found

# The umbrella target other projects link: find_package(meshgrad) + meshgrad::meshgrad.
add_library(meshgrad INTERFACE)
target_link_libraries(meshgrad INTERFACE meshgrad_autograd meshgrad_layers meshgrad_mesh meshgrad_models)
if(MESHGRAD_SANITIZE)
  # Sanitized libraries call into the sanitizers' runtimes: a program that links them links those too.
  target_link_options(meshgrad INTERFACE -fsanitize=address,undefined)
endif()

if(MESHGRAD_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(MESHGRAD_BUILD_BENCH)
  add_subdirectory(bench)
endif()

include(MeshgradInstall)
