# An embedded research build: COMA's mesh autoencoder on the ICT face, against an installed meshgrad
# (cmake -S . -B build -DCMAKE_PREFIX_PATH=PREFIX), with the compiler's default flags.
cmake_minimum_required(VERSION 3.20)
project(meshgrad_example_coma LANGUAGES CXX)
find_package(meshgrad REQUIRED)
add_executable(coma_autoencoder main.cpp)
target_link_libraries(coma_autoencoder PRIVATE meshgrad::meshgrad)
