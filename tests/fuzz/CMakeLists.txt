# libFuzzer targets for meshgrad's readers: a project of its own, configured by scripts/fuzz.sh with
# clang (never part of the default build). It compiles only the sources the readers need, with
# -fsanitize=fuzzer-no-link,address,undefined, and links each target with -fsanitize=fuzzer.
cmake_minimum_required(VERSION 3.20)
project(meshgrad_fuzz LANGUAGES CXX)
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "meshgrad fuzz: libFuzzer needs clang (configure with -DCMAKE_CXX_COMPILER=clang++; "
                      "scripts/install-deps.sh --fuzz installs it)")
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
get_filename_component(ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenMesh REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(OpenMP REQUIRED)

set(san -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
add_compile_options(-O1 -g -Wall -Wextra ${san})
add_link_options(${san})

# The readers and what they call; nothing that renders, trains or writes figures.
add_library(fuzz_readers STATIC
  ${ROOT}/autograd/base/npy.cpp
  ${ROOT}/layers/safetensors.cpp
  ${ROOT}/mesh/io.cpp
  ${ROOT}/mesh/ply_header.cpp
  ${ROOT}/mesh/validate.cpp
  ${ROOT}/mesh/topology.cpp
  ${ROOT}/mesh/decimate.cpp
  ${ROOT}/models/net/model_config.cpp
  ${ROOT}/models/data/dataset_fwh.cpp
  ${ROOT}/models/data/dataset_read.cpp)
target_compile_options(fuzz_readers PRIVATE -fsanitize=fuzzer-no-link)
target_include_directories(fuzz_readers PUBLIC ${ROOT})
target_link_libraries(fuzz_readers PUBLIC Eigen3::Eigen OpenMeshCore OpenMeshTools nlohmann_json::nlohmann_json
                      OpenMP::OpenMP_CXX)

foreach(t npy safetensors config mesh fwh)
  add_executable(fuzz_${t} fuzz_${t}.cpp)
  target_compile_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(fuzz_${t} PRIVATE fuzz_readers)
endforeach()
