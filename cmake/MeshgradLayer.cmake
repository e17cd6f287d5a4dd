# meshgrad_add_layer(NAME [DIR dir] DEPS ...): the library meshgrad_NAME of one folder (default: the
# current one), from its *.cpp files, sub-folders included (an INTERFACE library while the folder is
# header-only). Sub-folders named in EXCLUDE are skipped.
#
# Eigen's alignment is part of every layer's ABI: how Eigen allocates a matrix (and so how it must
# be freed) and the layout of fixed-size members follow it, and by default it follows the
# instruction set (16 bytes for SSE, 32 for AVX, 64 for AVX-512). Each layer fixes it at 64, the
# largest, for its own sources and for every program that links it (the exported targets carry
# the definitions), so a matrix made on one side of the library boundary is freed on the other
# whatever -march either side was compiled with.
set(MESHGRAD_EIGEN_ABI EIGEN_MAX_ALIGN_BYTES=64 EIGEN_MAX_STATIC_ALIGN_BYTES=64)
function(meshgrad_add_layer name)
  cmake_parse_arguments(L "" "DIR" "DEPS;EXCLUDE" ${ARGN})
  if(NOT L_DIR)
    set(L_DIR ${CMAKE_CURRENT_SOURCE_DIR})
  endif()
  file(GLOB_RECURSE srcs CONFIGURE_DEPENDS "${L_DIR}/*.cpp")
  foreach(ex IN LISTS L_EXCLUDE)
    list(FILTER srcs EXCLUDE REGEX "^${L_DIR}/${ex}/")
  endforeach()
  set(target meshgrad_${name})
  if(srcs)
    add_library(${target} STATIC ${srcs})
    meshgrad_precompile(${target} SHARED)
    set(scope PUBLIC)
  else()
    add_library(${target} INTERFACE)
    set(scope INTERFACE)
  endif()
  add_library(meshgrad::${name} ALIAS ${target})
  target_include_directories(${target} ${scope}
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
    $<INSTALL_INTERFACE:include/meshgrad>)
  target_link_libraries(${target} ${scope} ${L_DEPS})
  target_compile_features(${target} ${scope} cxx_std_17)
  target_compile_definitions(${target} ${scope} ${MESHGRAD_EIGEN_ABI})
  set_property(GLOBAL APPEND PROPERTY MESHGRAD_LAYERS ${target})
endfunction()
