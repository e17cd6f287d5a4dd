# One doctest executable per area (tests/<area>/*.cpp); every TEST_CASE becomes its own ctest test.
include(/usr/lib/cmake/doctest/doctest.cmake OPTIONAL RESULT_VARIABLE have_doctest_cmake)
if(NOT have_doctest_cmake)
  include(doctest OPTIONAL RESULT_VARIABLE have_doctest_cmake)
endif()

set(area_libs
  autograd meshgrad_autograd
  layers   meshgrad_layers
  mesh     meshgrad_mesh
  data     meshgrad_data
  models   meshgrad_models
  cli      meshgrad_models)
if(MESHGRAD_HAVE_MPI AND MPIEXEC_EXECUTABLE)
  list(APPEND area_libs dist meshgrad_models)  # mpirun -np 2 on loopback (docs/scale-out.md)
endif()

# Each test binary's files are compiled together as one translation unit (a unity build): most of a
# test file's compile time is instantiating the same Eigen, doctest and nlohmann/json templates as
# its neighbours, which a unity file does once (bench/README.md, "Build time"). So no two files of
# one area may define the same name at namespace scope, anonymous namespaces included (a unity file
# shares them); shared helpers live in the area's *_fixture.hpp / *_util.hpp headers. Editing one
# test file then recompiles its whole binary: -DMESHGRAD_UNITY_TESTS_BATCH=N (files per unity file)
# or -DMESHGRAD_UNITY_TESTS=OFF trade the fresh build's time for an edit's. The library targets are
# not unity-built: a batch lets the compiler inline across files, which may contract a * b + c into
# an FMA where it did not before and change the numbers.
option(MESHGRAD_UNITY_TESTS "Compile each test binary's files as unity files" ON)
set(MESHGRAD_UNITY_TESTS_BATCH 0 CACHE STRING "Test files per unity file (0: a whole test binary in one)")

# doctest's implementation and main(), compiled once for every test binary.
add_library(meshgrad_doctest_main OBJECT doctest_main.cpp)
target_link_libraries(meshgrad_doctest_main PRIVATE doctest::doctest)

list(LENGTH area_libs n)
math(EXPR last "${n} - 1")
foreach(i RANGE 0 ${last} 2)
  math(EXPR j "${i} + 1")
  list(GET area_libs ${i} area)
  list(GET area_libs ${j} lib)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/*.cpp)
  if(NOT srcs)
    continue()
  endif()
  # doctest_discover_tests splits names at ';' (a CMake list separator): such a test would be
  # registered as two names that match nothing and "pass" without running. Refuse them here.
  foreach(src ${srcs})
    file(STRINGS ${src} semicolon_cases REGEX "TEST_CASE\\(\"[^\"]*;")
    if(semicolon_cases)
      message(FATAL_ERROR "${src}: a TEST_CASE name contains ';', which ctest would split and never run: ${semicolon_cases}")
    endif()
  endforeach()
  set(t test_${area})
  add_executable(${t} ${srcs})
  target_link_libraries(${t} PRIVATE meshgrad_doctest_main ${lib} doctest::doctest)
  target_include_directories(${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${t} PRIVATE
    MESHGRAD_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    MESHGRAD_CLI="$<TARGET_FILE:meshgrad_cli>")
  if(MESHGRAD_UNITY_TESTS)
    # A batch parses the common headers once already: a precompiled header would save little more
    # than it costs to build.
    set_target_properties(${t} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE ${MESHGRAD_UNITY_TESTS_BATCH})
  else()
    meshgrad_precompile(${t} EXTRA <doctest/doctest.h>)
  endif()
  if(lib STREQUAL meshgrad_models)
    add_dependencies(${t} meshgrad_cli)  # these tests also run the binary
  endif()
  doctest_discover_tests(${t} TEST_PREFIX "${area}: " PROPERTIES TIMEOUT 600)
endforeach()
if(TARGET test_dist)
  # The program that tests/dist runs under mpirun to check GradSync against a plain reference.
  add_executable(dist_grad_sync_ranks dist/ranks/grad_sync_ranks.cpp)
  target_link_libraries(dist_grad_sync_ranks PRIVATE meshgrad_layers)
  # Its reference is w_r * g_r rounded, then added: no fused multiply-add may merge the two.
  target_compile_options(dist_grad_sync_ranks PRIVATE -ffp-contract=off)
  add_dependencies(test_dist dist_grad_sync_ranks)
  target_compile_definitions(test_dist PRIVATE MESHGRAD_MPIEXEC="${MPIEXEC_EXECUTABLE}"
                             MESHGRAD_GRAD_SYNC_RANKS="$<TARGET_FILE:dist_grad_sync_ranks>")
endif()

# The layering rule (docs/architecture.md): no file includes a folder above its own; and the check
# itself finds the two violations planted in tests/layering/bad/, naming file and line.
add_test(NAME "layering: no include reaches a layer above its own"
  COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/check_includes.cmake)
add_test(NAME "layering: the check names each planted violation"
  COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}/layering/bad -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/check_includes.cmake)
set_tests_properties("layering: the check names each planted violation" PROPERTIES
  WILL_FAIL OFF
  PASS_REGULAR_EXPRESSION "mesh/reaches_up.hpp:3: includes \"models/net/dr_net.hpp\".*models/data/reaches_up.cpp:4: includes \"models/train/train.hpp\".*2 include\\(s\\) reach")

# find_package(meshgrad) from another project: install to a scratch prefix, build a consumer.
add_test(NAME "install: find_package(meshgrad) consumer"
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DBIN=${PROJECT_BINARY_DIR}
          -DWORK=${CMAKE_CURRENT_BINARY_DIR}/consumer-check -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/check.cmake)
set_tests_properties("install: find_package(meshgrad) consumer" PROPERTIES TIMEOUT 600)

# The Python module (python/, docs/python.md): pytest files run by the interpreter it was built for,
# importing it from the build tree; they also run the CLI to compare against it.
if(MESHGRAD_PYTHON_TESTS)
  file(GLOB py_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/python/test_*.py)
  set(py_env PYTHONPATH=${PROJECT_BINARY_DIR}/python PYTHONDONTWRITEBYTECODE=1
      MESHGRAD_CLI=$<TARGET_FILE:meshgrad_cli> MESHGRAD_SOURCE_DIR=${PROJECT_SOURCE_DIR})
  if(MESHGRAD_SANITIZE)
    # The module is ASan-built but the interpreter is not: the ASan runtime must be loaded first,
    # so it is preloaded, and libstdc++ with it (the interpreter does not link it, and ASan's
    # __cxa_throw interceptor finds no real __cxa_throw unless libstdc++ is loaded when ASan starts:
    # every C++ exception, e.g. a shape error, was a CHECK failure and an abort). CPython keeps its
    # objects alive at exit on purpose, which LeakSanitizer reports by the thousand, so leak checking
    # is off for the interpreter (and the CLI it runs); the doctest suites check the library's and
    # the CLI's leaks.
    foreach(lib libasan libstdc++)
      execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=${lib}.so
                      OUTPUT_VARIABLE path_${lib} OUTPUT_STRIP_TRAILING_WHITESPACE)
    endforeach()
    list(APPEND py_env LD_PRELOAD=${path_libasan}:${path_libstdc++} ASAN_OPTIONS=detect_leaks=0:abort_on_error=1)
  endif()
  foreach(file ${py_tests})
    get_filename_component(name ${file} NAME_WE)
    string(REGEX REPLACE "^test_" "" name ${name})
    add_test(NAME "python: ${name}"
      COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider
              --basetemp=${CMAKE_CURRENT_BINARY_DIR}/python-tmp-${name} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_${name}.py)
    set_tests_properties("python: ${name}" PROPERTIES TIMEOUT 300 ENVIRONMENT "${py_env}")
  endforeach()
endif()

# report.html in a real browser (tests/browser/report_html_test.py, docs/evaluation.md): a tiny
# run's eval, the page opened in headless Chromium (software WebGL), its screenshot checked for
# drawn meshes and its console for errors. Without Chromium or python3-pil it fails and says so.
if(Python3_EXECUTABLE)
  set(browser_python ${Python3_EXECUTABLE})
else()
  set(browser_python /usr/bin/python3)
endif()
add_test(NAME "browser: report.html renders in headless Chromium"
  COMMAND ${browser_python} ${CMAKE_CURRENT_SOURCE_DIR}/browser/report_html_test.py --cli $<TARGET_FILE:meshgrad_cli>
          --source ${PROJECT_SOURCE_DIR} --work ${CMAKE_CURRENT_BINARY_DIR}/browser-report
          --screenshot ${CMAKE_CURRENT_BINARY_DIR}/browser-report/screenshot.png)
set_tests_properties("browser: report.html renders in headless Chromium" PROPERTIES LABELS browser TIMEOUT 600)
