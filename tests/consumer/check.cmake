# Installs the built tree into WORK/prefix and builds tests/consumer against it with the compiler's
# default flags (no -march, whatever the library was built with), then runs it on the ICT neutral;
# the same for each project in examples/.
file(REMOVE_RECURSE ${WORK})
execute_process(COMMAND ${CMAKE_COMMAND} --install ${BIN} --prefix ${WORK}/prefix RESULT_VARIABLE rc OUTPUT_QUIET)
if(rc)
  message(FATAL_ERROR "cmake --install failed (${rc})")
endif()
# The exported targets carry the ABI (Eigen's alignment) and none of the library's own build flags.
file(GLOB targets ${WORK}/prefix/lib*/cmake/meshgrad/meshgradTargets.cmake)
file(READ "${targets}" exported)
if(NOT exported MATCHES "EIGEN_MAX_ALIGN_BYTES=64" OR NOT exported MATCHES "EIGEN_MAX_STATIC_ALIGN_BYTES=64")
  message(FATAL_ERROR "${targets} does not carry EIGEN_MAX_ALIGN_BYTES=64 and EIGEN_MAX_STATIC_ALIGN_BYTES=64")
endif()
if(exported MATCHES "-march")
  message(FATAL_ERROR "${targets} passes -march on to its users")
endif()
# Each project builds in its own folder with only CMAKE_PREFIX_PATH set, then runs with its arguments:
# the consumer on the ICT neutral, and the README's examples/ (COMA on the ICT face, a custom op).
function(build_and_run name dir exe)
  execute_process(COMMAND ${CMAKE_COMMAND} -S ${dir} -B ${WORK}/build-${name} -DCMAKE_PREFIX_PATH=${WORK}/prefix
                  RESULT_VARIABLE rc)
  if(rc)
    message(FATAL_ERROR "configuring ${dir} against the installed meshgrad failed (${rc})")
  endif()
  execute_process(COMMAND ${CMAKE_COMMAND} --build ${WORK}/build-${name} RESULT_VARIABLE rc)
  if(rc)
    message(FATAL_ERROR "building ${dir} failed (${rc})")
  endif()
  execute_process(COMMAND ${WORK}/build-${name}/${exe} ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc STREQUAL "0")
    message(FATAL_ERROR "${exe} failed (${rc}): ${out}${err}")
  endif()
  message(STATUS "${out}")
endfunction()
build_and_run(consumer ${SRC}/tests/consumer consumer ${SRC}/data/ict-face/neutral.obj)
build_and_run(coma ${SRC}/examples/coma_autoencoder coma_autoencoder ${SRC}/data/ict-face)
build_and_run(custom_op ${SRC}/examples/custom_op custom_op)
