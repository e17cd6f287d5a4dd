# Another project's build: nothing but find_package(meshgrad) and the compiler's default flags.
cmake_minimum_required(VERSION 3.20)
project(meshgrad_consumer LANGUAGES CXX)
find_package(meshgrad REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE meshgrad::meshgrad)
