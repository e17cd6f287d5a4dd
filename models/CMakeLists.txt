# The application layer, one library per sub-folder, each linking only the ones below it
# (docs/architecture.md): data <- net <- baselines <- train <- infer <- eval <- cli.
set(below meshgrad_layers meshgrad_mesh)
foreach(part data net baselines train infer eval)
  meshgrad_add_layer(${part} DIR ${CMAKE_CURRENT_SOURCE_DIR}/${part} DEPS ${below})
  set(below meshgrad_${part})
endforeach()
# Everything the application layer offers a program that links it (the CLI, the Python module, bench/).
add_library(meshgrad_models INTERFACE)
add_library(meshgrad::models ALIAS meshgrad_models)
target_link_libraries(meshgrad_models INTERFACE meshgrad_eval)
set_property(GLOBAL APPEND PROPERTY MESHGRAD_LAYERS meshgrad_models)

file(GLOB cli_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
add_executable(meshgrad_cli ${cli_srcs})
set_target_properties(meshgrad_cli PROPERTIES OUTPUT_NAME meshgrad RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
target_link_libraries(meshgrad_cli PRIVATE meshgrad_models)
target_compile_definitions(meshgrad_cli PRIVATE MESHGRAD_VERSION="${PROJECT_VERSION}")
# report.html's page template and three.js, compiled into the binary (cmake/ThreeJs.cmake).
include(ThreeJs)
target_sources(meshgrad_cli PRIVATE ${MESHGRAD_REPORT_ASSETS_CPP})
# The CLI's files parse options and call the libraries, so they compile as one unity file (each
# command in a namespace of its own): the headers are parsed once instead of seventeen times
# (bench/README.md, "Build time"). The generated assets file stays apart, as it changes on its own.
set_target_properties(meshgrad_cli PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
set_source_files_properties(${MESHGRAD_REPORT_ASSETS_CPP} PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
