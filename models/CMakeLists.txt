# The disentangling network, baselines, training stages, datasets; the CLI is models/cli/.
meshgrad_add_layer(models DEPS meshgrad_layers meshgrad_mesh EXCLUDE cli)
file(GLOB cli_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
add_executable(meshgrad_cli ${cli_srcs})
set_target_properties(meshgrad_cli PROPERTIES OUTPUT_NAME meshgrad RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
target_link_libraries(meshgrad_cli PRIVATE meshgrad_models)
target_compile_definitions(meshgrad_cli PRIVATE MESHGRAD_VERSION="${PROJECT_VERSION}")
# report.html's page template and three.js, compiled into the binary (cmake/ThreeJs.cmake).
include(ThreeJs)
target_sources(meshgrad_cli PRIVATE ${MESHGRAD_REPORT_ASSETS_CPP})
