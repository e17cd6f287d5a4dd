# meshgrad_precompile(TARGET [EXTRA header...]): with MESHGRAD_PCH=ON, TARGET's sources start from
# one precompiled header of what nearly all of them parse anyway (Eigen, nlohmann/json, the standard
# library), instead of parsing it again in each file; EXTRA headers follow (doctest for the test
# binaries). Only targets of eight or more files use one. Off by default: since the dense product
# is compiled once (autograd/gemm.cpp) and the test binaries are unity builds, building the headers
# (about 11 s each) costs more than they save; the CLI and the libraries under it built in 263 s
# without them and 308 s with them (bench/README.md, "Build time"). Only third-party and standard
# headers go in, so no file sees a declaration of ours that it does not include itself.
option(MESHGRAD_PCH "Precompile the common third-party headers of each target of eight or more files" OFF)

set(MESHGRAD_PCH_HEADERS
  <Eigen/Dense> <nlohmann/json.hpp>
  <algorithm> <cmath> <cstdint> <cstdio> <cstring> <filesystem> <fstream> <functional> <map> <memory>
  <sstream> <string> <vector>)

function(meshgrad_precompile target)
  cmake_parse_arguments(P "" "" "EXTRA" ${ARGN})
  if(NOT MESHGRAD_PCH)
    return()
  endif()
  get_target_property(srcs ${target} SOURCES)
  list(FILTER srcs INCLUDE REGEX "\\.cpp$")
  list(LENGTH srcs n)
  if(n LESS 8)
    return()
  endif()
  target_precompile_headers(${target} PRIVATE ${MESHGRAD_PCH_HEADERS} ${P_EXTRA})
endfunction()
