# meshgrad_precompile(TARGET [FIRST header...] [EXTRA header...]): TARGET's sources start from one
# precompiled header of what nearly all of them parse anyway (Eigen, nlohmann/json, the standard
# library), instead of parsing it again in each file. FIRST headers come before those (pybind11's
# must precede every standard header), EXTRA after (doctest for the test binaries). A target with
# fewer than three sources gains nothing (the header is compiled once per target) and is left as
# it is; MESHGRAD_PCH=OFF turns it off everywhere. Only third-party and standard headers go in, so
# no file sees a declaration of ours that it does not include itself.
option(MESHGRAD_PCH "Precompile the common third-party headers of each multi-file target" ON)

set(MESHGRAD_PCH_HEADERS
  <Eigen/Dense> <nlohmann/json.hpp>
  <algorithm> <cmath> <cstdint> <cstdio> <cstring> <filesystem> <fstream> <functional> <map> <memory>
  <sstream> <string> <vector>)

function(meshgrad_precompile target)
  cmake_parse_arguments(P "" "" "FIRST;EXTRA" ${ARGN})
  if(NOT MESHGRAD_PCH)
    return()
  endif()
  get_target_property(srcs ${target} SOURCES)
  list(FILTER srcs INCLUDE REGEX "\\.cpp$")
  list(LENGTH srcs n)
  if(n LESS 3)
    return()
  endif()
  target_precompile_headers(${target} PRIVATE ${P_FIRST} ${MESHGRAD_PCH_HEADERS} ${P_EXTRA})
endfunction()
