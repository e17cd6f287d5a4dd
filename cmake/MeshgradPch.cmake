# meshgrad_precompile(TARGET [SHARED] [EXTRA header...]): TARGET's sources start from one precompiled header
# of what nearly all of them parse anyway (Eigen, nlohmann/json, the standard library), instead of
# parsing it again in each file; EXTRA headers follow (doctest for the test binaries). Building the
# header costs about as much as three files save, and loading it costs a file that does not use
# Eigen about a second, so only targets of eight or more files use one (bench/README.md, "Build
# time"); MESHGRAD_PCH=OFF turns it off everywhere. Only third-party and standard headers go in, so
# no file sees a declaration of ours that it does not include itself. SHARED (the libraries, which
# are compiled with the same flags and definitions) builds the header once, in the first such
# target, and every later one reuses it, since each copy would be the same file (bench/README.md,
# "The CLI-only build").
option(MESHGRAD_PCH "Precompile the common third-party headers of each target of eight or more files" ON)

set(MESHGRAD_PCH_HEADERS
  <Eigen/Dense> <nlohmann/json.hpp>
  <algorithm> <cmath> <cstdint> <cstdio> <cstring> <filesystem> <fstream> <functional> <map> <memory>
  <sstream> <string> <vector>)

function(meshgrad_precompile target)
  cmake_parse_arguments(P "SHARED" "" "EXTRA" ${ARGN})
  if(NOT MESHGRAD_PCH)
    return()
  endif()
  get_target_property(srcs ${target} SOURCES)
  list(FILTER srcs INCLUDE REGEX "\\.cpp$")
  list(LENGTH srcs n)
  if(n LESS 8)
    return()
  endif()
  if(P_SHARED)
    get_property(host GLOBAL PROPERTY MESHGRAD_PCH_SHARED_HOST)
    if(host)
      target_precompile_headers(${target} REUSE_FROM ${host})
      return()
    endif()
    set_property(GLOBAL PROPERTY MESHGRAD_PCH_SHARED_HOST ${target})
  endif()
  target_precompile_headers(${target} PRIVATE ${MESHGRAD_PCH_HEADERS} ${P_EXTRA})
endfunction()
