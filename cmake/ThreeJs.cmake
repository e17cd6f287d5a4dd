# three.js for report.html (docs/evaluation.md): the pinned npm package `three`, fetched once into
# the build tree at configure time with `npm pack` (npm checks the tarball against the registry's
# integrity hash), then embedded with the page template models/eval/report_template.html into the CLI
# at build time (cmake/EmbedReportAssets.cmake). The page itself loads nothing from the network.
# Without npm, or when `npm pack` fails, the configure says so in a warning and the CLI's eval
# writes report.md but skips report.html, with one line on stderr.
# Defines MESHGRAD_REPORT_ASSETS_CPP (the generated source; add it to the CLI) and
# MESHGRAD_HAVE_THREE.
set(MESHGRAD_THREE_VERSION 0.170.0 CACHE STRING
    "three.js version report.html embeds (npm package three; the last with a self-contained three.module.min.js)")
set(_three_dir ${PROJECT_BINARY_DIR}/three-${MESHGRAD_THREE_VERSION})
set(_three_files package/build/three.module.min.js package/examples/jsm/controls/OrbitControls.js package/LICENSE)
set(_three_module ${_three_dir}/package/build/three.module.min.js)
set(_three_orbit ${_three_dir}/package/examples/jsm/controls/OrbitControls.js)

set(_three_problem "")
if(NOT EXISTS ${_three_module} OR NOT EXISTS ${_three_orbit})
  find_program(MESHGRAD_NPM npm)
  if(NOT MESHGRAD_NPM)
    set(_three_problem "npm was not found")
  else()
    file(MAKE_DIRECTORY ${_three_dir})
    set(_tgz ${_three_dir}/three-${MESHGRAD_THREE_VERSION}.tgz)
    execute_process(COMMAND ${MESHGRAD_NPM} pack three@${MESHGRAD_THREE_VERSION} --silent --pack-destination ${_three_dir}
                    WORKING_DIRECTORY ${_three_dir} RESULT_VARIABLE _rc OUTPUT_QUIET ERROR_VARIABLE _err)
    if(NOT _rc EQUAL 0 OR NOT EXISTS ${_tgz})
      string(STRIP "${_err}" _err)
      set(_three_problem "`npm pack three@${MESHGRAD_THREE_VERSION}` failed (${_err})")
    else()
      file(ARCHIVE_EXTRACT INPUT ${_tgz} DESTINATION ${_three_dir} PATTERNS ${_three_files})
      file(REMOVE ${_tgz})
      if(NOT EXISTS ${_three_module} OR NOT EXISTS ${_three_orbit})
        set(_three_problem "three@${MESHGRAD_THREE_VERSION} has no build/three.module.min.js or OrbitControls.js")
      endif()
    endif()
  endif()
endif()

set(MESHGRAD_REPORT_ASSETS_CPP ${PROJECT_BINARY_DIR}/generated/report_assets.cpp)
set(_page ${PROJECT_SOURCE_DIR}/models/eval/report_template.html)
set(_embed ${PROJECT_SOURCE_DIR}/cmake/EmbedReportAssets.cmake)
if(_three_problem)
  set(MESHGRAD_HAVE_THREE OFF)
  message(WARNING "meshgrad: ${_three_problem}: `meshgrad eval` will write report.md but not report.html, and the "
                  "browser test will fail. Install npm (scripts/install-deps.sh) and reconfigure.")
  set(_three_args -DTHREE= -DORBIT=)
  set(_three_deps "")
else()
  set(MESHGRAD_HAVE_THREE ON)
  message(STATUS "meshgrad: report.html embeds three.js ${MESHGRAD_THREE_VERSION} (${_three_dir})")
  set(_three_args -DTHREE=${_three_module} -DORBIT=${_three_orbit})
  set(_three_deps ${_three_module} ${_three_orbit})
endif()
add_custom_command(OUTPUT ${MESHGRAD_REPORT_ASSETS_CPP}
  COMMAND ${CMAKE_COMMAND} -DPAGE=${_page} ${_three_args} -DVERSION=${MESHGRAD_THREE_VERSION}
          -DOUTPUT=${MESHGRAD_REPORT_ASSETS_CPP} -P ${_embed}
  DEPENDS ${_page} ${_embed} ${_three_deps}
  COMMENT "Embedding report.html's template and three.js ${MESHGRAD_THREE_VERSION}"
  VERBATIM)
