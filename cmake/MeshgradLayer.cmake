# meshgrad_add_layer(NAME [DIR dir] DEPS ...): the library meshgrad_NAME of one folder (default: the
# current one), from its *.cpp files, sub-folders included (an INTERFACE library while the folder is
# header-only). Sub-folders named in EXCLUDE are skipped.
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
  set_property(GLOBAL APPEND PROPERTY MESHGRAD_LAYERS ${target})
endfunction()
