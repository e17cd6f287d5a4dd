# A custom op with its own backward and its gradient check, against an installed meshgrad.
cmake_minimum_required(VERSION 3.20)
project(meshgrad_example_custom_op LANGUAGES CXX)
find_package(meshgrad REQUIRED)
add_executable(custom_op main.cpp)
target_link_libraries(custom_op PRIVATE meshgrad::meshgrad)
